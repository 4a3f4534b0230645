; Annotated tasks for Blocksworld (HTN-Maker style).  A goal atom (on a b) maps onto
; (make-on a b) and (on-table a) onto (make-on-table a), because their effects unify.
(define (tasks blocksworld-tasks)
  ; Block ?x ends up standing on the table.
  (:task make-on-table
    :parameters (?x - block)
    :precondition ()
    :effect (and (on-table ?x)))

  ; Block ?x ends up standing directly on block ?y.
  (:task make-on
    :parameters (?x - block ?y - block)
    :precondition ()
    :effect (and (on ?x ?y)))
)
