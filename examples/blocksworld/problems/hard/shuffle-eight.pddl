; Eight blocks in three towers are rearranged into two towers of four.
;
; initial: C/A/F | H/B | D/G/E    (each stack listed bottom/.../top)
; goal:    A/E/C/G | B/D/H/F
(define (problem shuffle-eight)
  (:domain blocksworld)
  (:objects A B C D E F G H - block)
  (:init
    (hand-empty)
    (on-table C) (on A C) (on F A) (clear F)
    (on-table H) (on B H) (clear B)
    (on-table D) (on G D) (on E G) (clear E)
  )
  (:goal (and
    (on-table A) (on-table B) (on E A) (on C E)
    (on G C) (on D B) (on H D) (on F H)
    (clear G) (clear F)
  ))
)
