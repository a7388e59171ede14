//! The strategy dialogue of GRAB and of a DROP with a target: the robot lists the feasible grasps (or ways to put
//! the object down); one is taken at once, several are offered to the operator (`SELECT STRATEGY`), who answers
//! `USE STRATEGY` within `strategy.timeout_s`, after which the config's policy takes the best or fails the motion.
//! A DROP whose place is out of reach walks to the stance the robot names first, once (scheduler rule 10).

use std::time::{Duration, Instant};

use rcp_protocol::encode::{Reply, ReplyBody, SelectStrategy};
use rcp_protocol::{CommandId, KoCode, Motion};

use super::{Approach, Phase, Scheduler};
use crate::config::StrategyPolicy;
use crate::core::sessions::Sessions;
use crate::core::{ko_body, Action, Refusal, RobotRequest, SessionId};
use crate::robot::{DropOffer, MotionGoal, RobotError, Strategy};

/// How many GRABs' offers QUERY STRATEGY can answer for.
pub(in crate::core) const OFFERS_KEPT: usize = 64;

impl Scheduler {
    /// The robot's answer to a DROP with a target: the ways to put the object down from here, or where to walk to
    /// first (once: a DROP that has walked and is still out of reach is refused).
    pub(in crate::core) fn on_drop_strategies(
        &mut self,
        id: CommandId,
        result: Result<DropOffer, RobotError>,
        now: Instant,
        sessions: &mut Sessions,
        out: &mut Vec<Action>,
    ) {
        let Some(r) = self.running.iter_mut().find(|r| r.id == id && matches!(r.phase, Phase::ListingStrategies)) else {
            return;
        };
        let result = match result {
            Ok(DropOffer::Here { strategies, place }) => {
                r.place = Some(place);
                Ok(strategies)
            }
            Ok(DropOffer::WalkFirst { stand, place }) if r.interrupted_by.is_none() && r.approach == Approach::None => {
                // The walk is this DROP's first motion: its acceptance is the DROP's STARTED.
                r.approach = Approach::Walking;
                r.phase = Phase::Starting;
                let walk = Motion::GotoPoint { x_m: stand[0], y_m: stand[1] };
                tracing::info!(command = id.0, x = stand[0], y = stand[1], place = ?place, "DROP walks to where its arm reaches");
                out.push(Action::Robot(RobotRequest::StartMotion(MotionGoal::plain(id, walk))));
                return;
            }
            Ok(DropOffer::WalkFirst { stand, place }) => Err(RobotError::Rejected {
                planner: "/arm_planner/list_drop_strategies".into(),
                reason: format!(
                    "the place ({:.3}, {:.3}) is still out of the arm's reach after walking; it asks to stand at \
                     ({:.3}, {:.3})",
                    place[0], place[1], stand[0], stand[1]
                ),
            }),
            Err(e) => Err(e),
        };
        self.on_strategies(id, result, now, sessions, out);
    }

    /// What the robot offered a GRAB (or a DROP, from [`Scheduler::on_drop_strategies`]): none ends it, one starts
    /// it, several go to the operator.
    pub(in crate::core) fn on_strategies(
        &mut self,
        id: CommandId,
        result: Result<Vec<Strategy>, RobotError>,
        now: Instant,
        sessions: &mut Sessions,
        out: &mut Vec<Action>,
    ) {
        let Some(index) = self.running.iter().position(|r| r.id == id && matches!(r.phase, Phase::ListingStrategies)) else {
            return;
        };
        if let Ok(list) = &result {
            self.remember_offer(id, list.clone());
        }
        let r = &mut self.running[index];
        let result = result.map(|list| list.into_iter().map(|s| s.name).collect::<Vec<_>>());
        let failure = match (r.interrupted_by, result) {
            (Some(by), _) => Some(by.body()),
            (None, Err(e)) => Some(ko_body(&e)),
            (None, Ok(list)) if list.is_empty() => Some(ReplyBody::Ko {
                code: KoCode::NoStrategy,
                text: format!("no feasible way to {} {}", verb_of(&r.motion), object_of(&r.motion)),
            }),
            (None, Ok(mut list)) if list.len() == 1 => {
                r.phase = Phase::Starting;
                out.push(Action::Robot(RobotRequest::StartMotion(r.goal(list.pop()))));
                None
            }
            (None, Ok(list)) => {
                let deadline = now + Duration::from_secs_f64(self.config.strategy.timeout_s.max(0.0));
                let select = SelectStrategy { command: id, strategies: list.clone() };
                r.phase = Phase::Choosing { strategies: list, deadline };
                let session = r.session;
                sessions.send(out, session, Some(id), select.to_string());
                None
            }
        };
        if let Some(body) = failure {
            let r = self.running.remove(index);
            let failed = r.interrupted_by.is_none();
            sessions.reply(out, r.session, Reply { id, body });
            if failed {
                self.failed(&r, sessions, out);
            }
            self.ended(id, sessions, out);
            self.pump(sessions, out);
        }
    }

    /// Keeps what the robot offered a GRAB or DROP, for QUERY STRATEGY, the last [`OFFERS_KEPT`] of them.
    fn remember_offer(&mut self, id: CommandId, offered: Vec<Strategy>) {
        self.offers.retain(|(grab, _)| *grab != id);
        if self.offers.len() >= OFFERS_KEPT {
            self.offers.pop_front();
        }
        self.offers.push_back((id, offered));
    }

    /// QUERY STRATEGY `command`: the strategies the robot offered that GRAB or DROP, with their scores, best first.
    pub(in crate::core) fn query_strategy(&self, command: CommandId) -> Result<String, Refusal> {
        if let Some((_, offered)) = self.offers.iter().find(|(grab, _)| *grab == command) {
            return Ok(rcp_protocol::encode::strategies_result(command, offered.iter().map(|s| (s.name.as_str(), s.score))));
        }
        let listing = self.running.iter().any(|r| r.id == command && matches!(r.phase, Phase::ListingStrategies));
        let grab_waiting = self
            .queue
            .iter()
            .chain(&self.direct)
            .any(|p| p.id == command && matches!(p.motion, Motion::Grab { .. } | Motion::Drop { target: Some(_), .. }));
        let text = if listing {
            format!("command {command} is asking the robot for its strategies: ask again once SELECT STRATEGY comes")
        } else if grab_waiting {
            format!("command {command} has not started: its strategies are listed when it does")
        } else {
            format!(
                "the robot offered command {command} no strategies (only a GRAB or a DROP with a target is offered any, \
                 the last {OFFERS_KEPT} are kept)"
            )
        };
        Err(Refusal::new(KoCode::NoData, text))
    }

    /// USE STRATEGY FOR `command`: one of those offered, case aside.
    pub(in crate::core) fn use_strategy(
        &mut self,
        session: SessionId,
        id: CommandId,
        command: CommandId,
        strategy: &str,
        sessions: &mut Sessions,
        out: &mut Vec<Action>,
    ) -> Result<(), Refusal> {
        let Some(r) = self.running.iter_mut().find(|r| r.id == command && matches!(r.phase, Phase::Choosing { .. })) else {
            return Err(Refusal::new(KoCode::NotWaiting, format!("command {command} is not waiting for a strategy")));
        };
        let Phase::Choosing { strategies, .. } = &r.phase else { return Ok(()) };
        let Some(chosen) = strategies.iter().find(|s| s.eq_ignore_ascii_case(strategy)).cloned() else {
            let text = format!("{strategy:?} was not offered; offered [{}]", strategies.join(", "));
            return Err(Refusal::new(KoCode::UnknownStrategy, text));
        };
        r.phase = Phase::Starting;
        let goal = r.goal(Some(chosen));
        sessions.reply(out, session, Reply::completed(id, None));
        out.push(Action::Robot(RobotRequest::StartMotion(goal)));
        Ok(())
    }

    /// The dialogues whose time ran out by `now` end as the policy says.
    pub(in crate::core) fn expire_choices(&mut self, now: Instant, sessions: &mut Sessions, out: &mut Vec<Action>) {
        let timed_out: Vec<CommandId> = self
            .running
            .iter()
            .filter(|r| matches!(r.phase, Phase::Choosing { deadline, .. } if deadline <= now))
            .map(|r| r.id)
            .collect();
        for id in timed_out {
            let Some(index) = self.running.iter().position(|r| r.id == id) else { continue };
            match self.config.strategy.on_timeout {
                StrategyPolicy::TakeBest => {
                    let r = &mut self.running[index];
                    let Phase::Choosing { strategies, .. } = &r.phase else { continue };
                    let best = strategies.first().cloned();
                    r.phase = Phase::Starting;
                    out.push(Action::Robot(RobotRequest::StartMotion(r.goal(best))));
                }
                StrategyPolicy::Fail => {
                    let r = self.running.remove(index);
                    let text = format!("no USE STRATEGY FOR {id} within {} s", self.config.strategy.timeout_s);
                    sessions.reply(out, r.session, Reply::ko(id, KoCode::StrategyTimeout, text));
                    self.failed(&r, sessions, out);
                    self.ended(id, sessions, out);
                }
            }
        }
    }

    /// When the earliest dialogue runs out of time.
    pub(in crate::core) fn next_choice_deadline(&self) -> Option<Instant> {
        self.running
            .iter()
            .filter_map(|r| match r.phase {
                Phase::Choosing { deadline, .. } => Some(deadline),
                _ => None,
            })
            .min()
    }
}

/// How the NO_STRATEGY text names what a GRAB or DROP was for.
fn object_of(motion: &Motion) -> String {
    match motion {
        Motion::Grab { object } | Motion::GotoObject { object } => object.to_string(),
        Motion::Drop { object, target: Some(target) } => format!("{object} {target}"),
        Motion::Drop { object, target: None } => object.to_string(),
        other => other.name().to_owned(),
    }
}

/// What the NO_STRATEGY text says the motion was to do.
fn verb_of(motion: &Motion) -> &'static str {
    match motion {
        Motion::Drop { .. } => "put down",
        _ => "grasp",
    }
}
