; Search and rescue: robots search zones for victims and carry them to a shelter.
; A small PDDL domain written as the few-shot example of Vision2HTN's prompts.
(define (domain search-and-rescue)
  (:requirements :strips :typing)
  (:types robot zone victim)

  (:predicates
    (robot-at ?r - robot ?z - zone)     ; robot ?r is in zone ?z
    (adjacent ?z1 - zone ?z2 - zone)    ; a robot can drive from ?z1 to ?z2
    (victim-at ?v - victim ?z - zone)   ; victim ?v is in zone ?z
    (located ?v - victim)               ; a robot has found victim ?v
    (shelter ?z - zone)                 ; zone ?z is a shelter
    (free ?r - robot)                   ; robot ?r carries nobody
    (carrying ?r - robot ?v - victim)   ; robot ?r carries victim ?v
    (rescued ?v - victim)               ; victim ?v is safe in a shelter
  )

  (:action drive
    :parameters (?r - robot ?from - zone ?to - zone)
    :precondition (and (robot-at ?r ?from) (adjacent ?from ?to))
    :effect (and (not (robot-at ?r ?from)) (robot-at ?r ?to))
  )

  (:action search
    :parameters (?r - robot ?z - zone ?v - victim)
    :precondition (and (robot-at ?r ?z) (victim-at ?v ?z))
    :effect (and (located ?v))
  )

  (:action pick-up
    :parameters (?r - robot ?v - victim ?z - zone)
    :precondition (and (robot-at ?r ?z) (victim-at ?v ?z) (located ?v) (free ?r))
    :effect (and (not (victim-at ?v ?z)) (not (free ?r)) (carrying ?r ?v))
  )

  (:action drop-off
    :parameters (?r - robot ?v - victim ?z - zone)
    :precondition (and (robot-at ?r ?z) (carrying ?r ?v) (shelter ?z))
    :effect (and (not (carrying ?r ?v)) (free ?r) (victim-at ?v ?z) (rescued ?v))
  )
)
