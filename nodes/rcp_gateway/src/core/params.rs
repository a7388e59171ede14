//! Parameters through the name map: `QUERY PARAM` lists the RCP names or reads one from its node, `SET` checks a
//! value against the map's type and range before the node sees it.

use rcp_protocol::encode::{self, Reply};
use rcp_protocol::{CommandId, KoCode};

use super::{ko_body, Action, GatewayCore, PendingOp, Refusal, RobotRequest, SessionId};
use crate::config::ParamSpec;
use crate::robot::{ParamKind, ParamValue, RobotError};

impl GatewayCore {
    /// QUERY PARAM without a name: every RCP parameter name.
    pub(super) fn list_params(&mut self, session: SessionId, id: CommandId, out: &mut Vec<Action>) {
        let names = self.config.params.keys().map(String::as_str);
        self.sessions.reply(out, session, Reply::completed(id, Some(encode::param_list_result(names))));
    }

    /// QUERY PARAM `name`: asks its node.
    pub(super) fn query_param(&mut self, session: SessionId, id: CommandId, name: String, out: &mut Vec<Action>) -> Result<(), Refusal> {
        let spec = self.param(&name)?;
        let (target, kind) = (spec.target(), spec.kind);
        self.begin_op(id, PendingOp::GetParam { session, name, kind })?;
        out.push(Action::Robot(RobotRequest::GetParam { id, target }));
        Ok(())
    }

    /// SET `name` `value`: a value of the map's type, within its range, goes to the node.
    pub(super) fn set_param(
        &mut self,
        session: SessionId,
        id: CommandId,
        name: String,
        value: &str,
        out: &mut Vec<Action>,
    ) -> Result<(), Refusal> {
        let spec = self.param(&name)?;
        let value = typed_value(&name, spec, value)?;
        let target = spec.target();
        self.begin_op(id, PendingOp::SetParam { session, name, value: value.clone() })?;
        out.push(Action::Robot(RobotRequest::SetParam { id, target, value }));
        Ok(())
    }

    /// The node's answer to a QUERY PARAM.
    pub(super) fn on_param(&mut self, id: CommandId, result: Result<ParamValue, RobotError>, out: &mut Vec<Action>) {
        let Some(PendingOp::GetParam { session, name, kind }) = self.end_op(id) else { return };
        let reply = match result {
            Ok(value) if value.kind() == kind => Reply::completed(id, Some(encode::param_result(&name, &value.to_string()))),
            Ok(value) => Reply::ko(
                id,
                KoCode::BadValue,
                format!("{name}: the node holds a {} where the name map says {kind}", value.kind()),
            ),
            Err(e) => Reply { id, body: ko_body(&e) },
        };
        self.sessions.reply(out, session, reply);
    }

    /// The node's answer to a SET.
    pub(super) fn on_param_set(&mut self, id: CommandId, result: Result<(), RobotError>, out: &mut Vec<Action>) {
        let Some(PendingOp::SetParam { session, name, value }) = self.end_op(id) else { return };
        let reply = match result {
            Ok(()) => Reply::completed(id, Some(encode::param_result(&name, &value.to_string()))),
            Err(e) => Reply { id, body: ko_body(&e) },
        };
        self.sessions.reply(out, session, reply);
    }

    fn param(&self, name: &str) -> Result<&ParamSpec, Refusal> {
        self.config
            .params
            .get(name)
            .ok_or_else(|| Refusal::new(KoCode::UnknownParam, format!("no parameter {name:?}; QUERY PARAM lists them")))
    }
}

/// SET's text as the name map's type, within its range.
fn typed_value(name: &str, spec: &ParamSpec, text: &str) -> Result<ParamValue, Refusal> {
    let wrong = || Refusal::new(KoCode::BadValue, format!("{name} takes a {} value, not {text:?}", spec.kind));
    let value = match spec.kind {
        ParamKind::Float => ParamValue::Float(text.parse::<f64>().ok().filter(|v| v.is_finite()).ok_or_else(wrong)?),
        ParamKind::Integer => ParamValue::Integer(text.parse::<i64>().map_err(|_| wrong())?),
        ParamKind::Bool => match text.to_ascii_lowercase().as_str() {
            "true" | "on" | "1" => ParamValue::Bool(true),
            "false" | "off" | "0" => ParamValue::Bool(false),
            _ => return Err(wrong()),
        },
        ParamKind::String => ParamValue::String(text.to_owned()),
    };
    let number = match value {
        ParamValue::Float(v) => Some(v),
        // Integers in the map's range are far below 2^53, so the conversion is exact where it matters.
        ParamValue::Integer(v) => Some(v as f64),
        _ => None,
    };
    if let Some(v) = number {
        let below = spec.min.is_some_and(|min| v < min);
        let above = spec.max.is_some_and(|max| v > max);
        if below || above {
            let show = |b: Option<f64>| b.map_or("-".to_owned(), |b| b.to_string());
            let text = format!("{name} {v} is outside [{}, {}]", show(spec.min), show(spec.max));
            return Err(Refusal::new(KoCode::OutOfRange, text));
        }
    }
    Ok(value)
}
