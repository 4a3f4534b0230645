; A tower of eight blocks becomes four towers of two, each top block from the upper half.
;
; initial: A/B/C/D/E/F/G/H    (each stack listed bottom/.../top)
; goal:    B/H | D/G | A/F | C/E
(define (problem eight-into-pairs)
  (:domain blocksworld)
  (:objects A B C D E F G H - block)
  (:init
    (hand-empty)
    (on-table A) (on B A) (on C B) (on D C) (on E D) (on F E) (on G F) (on H G) (clear H)
  )
  (:goal (and
    (on-table B) (on-table D) (on-table A) (on-table C)
    (on H B) (on G D) (on F A) (on E C)
    (clear H) (clear G) (clear F) (clear E)
  ))
)
