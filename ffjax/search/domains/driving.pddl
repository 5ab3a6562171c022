; ffjax driving domain: FFStreams++ (Jamal & Panov) maneuver decisions, PDDL2.1 with numeric fluents.
;
; A configuration ?q is a sampled trajectory end state; streams certify (traj ?q1 ?q2) plus exactly one
; maneuver-type fact per trajectory, its numeric attributes, and (checked_traj ?q1 ?q2 ?o) for every
; obstacle ?o it clears. Collision checking is NOT done by PDDL actions.
; Action costs (paper): keep_speed 5, keep_lane_yield 10, left/right change 1, overtake 3, stop 20; every
; action also adds the trajectory's cost J, (traj_cost ?q1 ?q2), so a plan costs sum(c + J).
; A maneuver action is one with a (traj ?q1 ?q2) precondition; it needs exactly one type fact
; (<maneuver>_traj ?q1 ?q2) and adds (+ c (traj_cost ?q1 ?q2)) to (cost) (ffjax.search.maneuvers reads both).
; Adding a maneuver = one action here + one Stream record in the planner's registry with the same action,
; type fact and c (PlannerConfig checks them against this file).
;
; Departures from the paper / the original general_domain.pddl (MaisJamal/ffstreams @d1f3987), and why:
; - The 9 check_*/begin_check/end_check actions are gone: checked_traj is certified by the collision
;   checker, and those actions only bloated grounding (numeric thresholds, 4-5 parameters).
; - (traj_cost ?q1 ?q2) is new: the paper ranks plans by maneuver constants only; adding J makes the
;   search pick the best trajectory within a maneuver as well.
; - overtake needs on_second_lane and there_is_front_obs (the paper's version), not on_init_lane (the
;   general domain's version); it does not change lanes.
; - stop is the stop-at-intersection maneuver: it needs before_intersection, which the world view sets
;   while the ego approaches an intersection (the original wrote it for 5 m < d < 20 m). The emergency
;   fallback when no plan exists lives outside the search.
; - idle stays a precondition as in the paper; it is static now (nothing deletes it), so grounding folds
;   it away, but a problem must still state (idle).
; - `next`, at_x/at_y/at_time and obst_at_x/obst_at_y are declared so problems carry the streams'
;   certificates for inspection and other planners; no action reads them.
;
; - left_change needs there_is_front_obs: a lane change needs a reason. With the paper's constants a lane
;   change (1) is cheaper than keep_speed (5), so without it the planner would weave on an empty road.
;   For the same reason right_change (back to the initial lane) needs (not (there_is_front_obs)): while the
;   slower obstacle has not been passed, overtake (3) is the cheapest way on.
;   left_return (new) is the same return from a second lane on the init lane's RIGHT: a route whose goal lane is
;   left of where the ego starts (CommonRoad scenarios; the paper's lanes never need it). It consumes the left
;   stream's trajectories (left_traj, cost 1 like right_change); from the init lane left_change applies to them
;   instead, and no lane lies left of a second lane on the left, so the two never compete for one trajectory.
; - safe_end / done / finish (new): the goal is (done), reached by `finish` from a configuration the
;   streams certified as a safe end (braking after the horizon stays collision-free), after moving at
;   least once. A 5 s trajectory that is collision-free but ends where a collision can no longer be
;   avoided (stopped in a conflict zone, cut in front of a faster car) is therefore not a plan on its
;   own; the planner's higher levels chain a second maneuver from such configurations.
; - Typed parameters everywhere, only requirements that are used, and no `(::action` typo.
(define (domain driving)
  (:requirements :strips :typing :negative-preconditions :universal-preconditions :fluents)
  (:types conf obstacles)
  (:predicates
    (ego_at ?q - conf)
    (traj ?q1 - conf ?q2 - conf)
    (next ?q1 - conf ?q2 - conf ?q3 - conf)
    (checked_traj ?q1 - conf ?q2 - conf ?o - obstacles)
    (idle)
    (moved_forward)
    (there_is_front_obs)
    (on_init_lane)
    (on_second_lane)
    (before_intersection)
    (safe_end ?q - conf)
    (done)
    (keep_speed_traj ?q1 - conf ?q2 - conf)
    (yield_traj ?q1 - conf ?q2 - conf)
    (left_traj ?q1 - conf ?q2 - conf)
    (right_traj ?q1 - conf ?q2 - conf)
    (overtake_traj ?q1 - conf ?q2 - conf)
    (stop_traj ?q1 - conf ?q2 - conf))
  (:functions
    (cost)
    (curr_time)
    (time_of_traj ?q1 - conf ?q2 - conf)
    (traj_cost ?q1 - conf ?q2 - conf)
    (at_x ?q - conf)
    (at_y ?q - conf)
    (at_time ?q - conf)
    (obst_at_x ?o - obstacles)
    (obst_at_y ?o - obstacles))

  (:action keep_speed
    :parameters (?q1 - conf ?q2 - conf)
    :precondition (and (ego_at ?q1) (traj ?q1 ?q2) (keep_speed_traj ?q1 ?q2) (idle)
                       (forall (?o - obstacles) (checked_traj ?q1 ?q2 ?o)))
    :effect (and (ego_at ?q2) (not (ego_at ?q1)) (moved_forward)
                 (increase (curr_time) (time_of_traj ?q1 ?q2))
                 (increase (cost) (+ 5 (traj_cost ?q1 ?q2)))))

  (:action keep_lane_yield
    :parameters (?q1 - conf ?q2 - conf)
    :precondition (and (ego_at ?q1) (traj ?q1 ?q2) (yield_traj ?q1 ?q2) (idle)
                       (forall (?o - obstacles) (checked_traj ?q1 ?q2 ?o)))
    :effect (and (ego_at ?q2) (not (ego_at ?q1)) (moved_forward)
                 (increase (curr_time) (time_of_traj ?q1 ?q2))
                 (increase (cost) (+ 10 (traj_cost ?q1 ?q2)))))

  (:action left_change
    :parameters (?q1 - conf ?q2 - conf)
    :precondition (and (ego_at ?q1) (traj ?q1 ?q2) (left_traj ?q1 ?q2) (idle) (on_init_lane)
                       (there_is_front_obs)
                       (forall (?o - obstacles) (checked_traj ?q1 ?q2 ?o)))
    :effect (and (ego_at ?q2) (not (ego_at ?q1)) (moved_forward)
                 (not (on_init_lane)) (on_second_lane)
                 (increase (curr_time) (time_of_traj ?q1 ?q2))
                 (increase (cost) (+ 1 (traj_cost ?q1 ?q2)))))

  (:action right_change
    :parameters (?q1 - conf ?q2 - conf)
    :precondition (and (ego_at ?q1) (traj ?q1 ?q2) (right_traj ?q1 ?q2) (idle) (on_second_lane)
                       (not (there_is_front_obs))
                       (forall (?o - obstacles) (checked_traj ?q1 ?q2 ?o)))
    :effect (and (ego_at ?q2) (not (ego_at ?q1)) (moved_forward)
                 (not (on_second_lane)) (on_init_lane)
                 (increase (curr_time) (time_of_traj ?q1 ?q2))
                 (increase (cost) (+ 1 (traj_cost ?q1 ?q2)))))

  (:action left_return
    :parameters (?q1 - conf ?q2 - conf)
    :precondition (and (ego_at ?q1) (traj ?q1 ?q2) (left_traj ?q1 ?q2) (idle) (on_second_lane)
                       (not (there_is_front_obs))
                       (forall (?o - obstacles) (checked_traj ?q1 ?q2 ?o)))
    :effect (and (ego_at ?q2) (not (ego_at ?q1)) (moved_forward)
                 (not (on_second_lane)) (on_init_lane)
                 (increase (curr_time) (time_of_traj ?q1 ?q2))
                 (increase (cost) (+ 1 (traj_cost ?q1 ?q2)))))

  (:action overtake
    :parameters (?q1 - conf ?q2 - conf)
    :precondition (and (ego_at ?q1) (traj ?q1 ?q2) (overtake_traj ?q1 ?q2) (idle) (on_second_lane)
                       (there_is_front_obs)
                       (forall (?o - obstacles) (checked_traj ?q1 ?q2 ?o)))
    :effect (and (ego_at ?q2) (not (ego_at ?q1)) (moved_forward)
                 (increase (curr_time) (time_of_traj ?q1 ?q2))
                 (increase (cost) (+ 3 (traj_cost ?q1 ?q2)))))

  (:action stop
    :parameters (?q1 - conf ?q2 - conf)
    :precondition (and (ego_at ?q1) (traj ?q1 ?q2) (stop_traj ?q1 ?q2) (idle) (before_intersection)
                       (forall (?o - obstacles) (checked_traj ?q1 ?q2 ?o)))
    :effect (and (ego_at ?q2) (not (ego_at ?q1)) (moved_forward)
                 (increase (curr_time) (time_of_traj ?q1 ?q2))
                 (increase (cost) (+ 20 (traj_cost ?q1 ?q2)))))

  (:action finish
    :parameters (?q - conf)
    :precondition (and (ego_at ?q) (safe_end ?q) (moved_forward))
    :effect (done)))
