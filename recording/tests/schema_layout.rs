//! The schema text says what the bytes hold: a small CDR decoder of its own, driven only by
//! each message's `ros2msg` schema (as Foxglove's is), reads every encoded message to its last
//! byte, and the values it finds, looked up by the schema's field names, give the message back.

mod common;

use arm_interfaces::*;
use arm_recording::Recordable;
use common::*;
use proptest::prelude::*;
use serde_json::{json, Map, Value};
use std::collections::BTreeMap;

/// A parsed `ros2msg` schema: the main type's fields, and each nested type's.
struct Schema {
    main: Vec<(String, String)>,
    nested: BTreeMap<String, Vec<(String, String)>>,
}

fn parse(text: &str) -> Schema {
    let sep = format!("{}\n", "=".repeat(80));
    let mut sections = text.split(sep.as_str());
    let fields = |s: &str| -> Vec<(String, String)> {
        s.lines()
            .filter(|l| !l.starts_with("MSG: "))
            .map(|l| l.split('#').next().unwrap().trim())
            .filter(|l| !l.is_empty())
            .map(|l| {
                let mut p = l.split_whitespace();
                let (t, n) = (p.next().unwrap(), p.next().unwrap());
                assert!(p.next().is_none(), "one type and one name per line: {l}");
                (t.to_string(), n.to_string())
            })
            .collect()
    };
    let main = fields(sections.next().unwrap());
    let nested = sections
        .map(|s| {
            let name = s.lines().next().unwrap().strip_prefix("MSG: ").unwrap();
            (name.to_string(), fields(s))
        })
        .collect();
    Schema { main, nested }
}

struct Cursor<'a> {
    data: &'a [u8],
    pos: usize,
}

impl Cursor<'_> {
    fn bytes(&mut self, align: usize, n: usize) -> &[u8] {
        // Alignment counts from the first byte after the 4-byte encapsulation header.
        let start = 4 + (self.pos - 4).div_ceil(align) * align;
        self.pos = start + n;
        &self.data[start..start + n]
    }
    fn u32(&mut self) -> u32 {
        u32::from_le_bytes(self.bytes(4, 4).try_into().unwrap())
    }
    fn value(&mut self, schema: &Schema, ty: &str) -> Value {
        if let Some(elem) = ty.strip_suffix("[]") {
            let n = self.u32();
            return Value::Array((0..n).map(|_| self.value(schema, elem)).collect());
        }
        match ty {
            "uint32" => json!(self.u32()),
            "uint64" => json!(u64::from_le_bytes(self.bytes(8, 8).try_into().unwrap())),
            "float64" => json!(f64::from_le_bytes(self.bytes(8, 8).try_into().unwrap())),
            "string" => {
                let n = self.u32() as usize;
                let b = self.bytes(1, n);
                assert_eq!(b.last(), Some(&0), "strings end with NUL");
                json!(std::str::from_utf8(&b[..n - 1]).unwrap())
            }
            nested => self.object(schema, &schema.nested[nested]),
        }
    }
    fn object(&mut self, schema: &Schema, fields: &[(String, String)]) -> Value {
        let mut m = Map::new();
        for (t, n) in fields {
            m.insert(n.clone(), self.value(schema, t));
        }
        Value::Object(m)
    }
}

/// The message as the schema reads it: a JSON object keyed by the schema's names.
fn read_by_schema<T: Recordable>(msg: &T) -> Value {
    let schema = parse(&T::schema_text());
    let mut buf = Vec::new();
    msg.encode(&mut buf);
    assert_eq!(&buf[..4], &[0, 1, 0, 0], "CDR_LE header");
    let mut c = Cursor { data: &buf, pos: 4 };
    let v = c.object(&schema, &schema.main);
    assert_eq!(
        c.pos,
        buf.len(),
        "{}: the schema accounts for every byte",
        T::SCHEMA_NAME
    );
    v
}

/// Reads `msg` by its schema, checks that its own JSON reader gives it back, and returns what
/// the schema read.
fn check<T: Recordable + PartialEq + std::fmt::Debug>(msg: &T) -> Value {
    let mut v = read_by_schema(msg);
    let back = v.clone();
    if let Some(flat) = v.get("coeffs").cloned() {
        // Trajectory: flattened [segment][joint][k] back to the nested arrays.
        let nj = v["n_joints"].as_u64().unwrap() as usize;
        let rows: Vec<Value> = flat
            .as_array()
            .unwrap()
            .chunks(QUINTIC_COEFFS)
            .map(|c| json!(c))
            .collect();
        let segs: Vec<Value> = rows.chunks(nj.max(1)).map(|s| json!(s)).collect();
        v["coeffs"] = json!(if nj == 0 { vec![] } else { segs });
    }
    assert_eq!(&T::from_json(&v).unwrap(), msg, "{}", T::SCHEMA_NAME);
    back
}

proptest! {
    #[test]
    fn joint_state_schema_matches_its_bytes(m in joint_state()) {
        check(&m);
    }
    #[test]
    fn joint_command_schema_matches_its_bytes(m in joint_command()) {
        let v = check(&m);
        let name = ControlLaw::from_u32(m.law)
            .map(|l| l.name().to_string())
            .unwrap_or(format!("unknown-{}", m.law));
        prop_assert_eq!(v["law_name"].as_str().unwrap(), name);
    }
    #[test]
    fn trajectory_schema_matches_its_bytes(m in trajectory()) {
        check(&m);
    }
    #[test]
    fn planner_status_schema_matches_its_bytes(m in planner_status()) {
        let v = check(&m);
        let name = m.phase().map(|p| p.name()).unwrap_or("unknown");
        prop_assert_eq!(v["phase_name"].as_str().unwrap(), name);
    }
    #[test]
    fn diagnostics_schema_matches_its_bytes(m in diagnostics()) {
        let v = check(&m);
        prop_assert_eq!(v["counters"].as_array().unwrap().len(), m.counters().count());
    }
    #[test]
    fn operator_request_schema_matches_its_bytes(m in operator_request()) {
        check(&m);
    }
}

#[test]
fn the_schema_names_the_fields_of_the_wire_struct_in_order_with_appended_fields_last() {
    let s = parse(&JointState::schema_text());
    let names: Vec<&str> = s.main.iter().map(|(_, n)| n.as_str()).collect();
    assert_eq!(
        names,
        [
            "seq",
            "stamp_ns",
            "publish_mono_ns",
            "n_joints",
            "status",
            "fault_code",
            "fault_axis",
            "q",
            "qd",
            "tau_measured",
            "tau_env",
            "last_command_seq",
            "commands_rejected",
            "sequence_gaps",
            "stale_ticks",
            "loop_latency_ns",
            // appended after recordings existed: last in the schema, whatever the struct's order
            "limited",
        ]
    );
    assert!(JointState::schema_text().contains("float64[] q  # joint positions, rad\n"));
    let d = parse(&Diagnostics::schema_text());
    assert_eq!(
        d.main.last().unwrap(),
        &("rbf_arm/Counter[]".to_string(), "counters".to_string())
    );
    assert_eq!(
        d.nested["rbf_arm/Counter"],
        [
            ("string".to_string(), "name".to_string()),
            ("uint64".to_string(), "value".to_string()),
        ]
    );
}

/// A recording made before `limited` was appended to JointState and JointCommand (the same
/// bytes without the last field) still decodes, with no limiter bits; one cut shorter fails.
#[test]
fn a_message_recorded_before_an_appended_field_decodes_with_its_default() {
    let mut state = JointState::zeroed(6);
    state.seq = 7;
    state.limited = 0b100;
    let mut command = arm_interfaces::JointCommand::zeroed(6, ControlLaw::Rbf);
    command.seq = 9;
    command.limited = 0b11;
    let mut bytes = Vec::new();
    state.encode(&mut bytes);
    assert_eq!(JointState::decode(&bytes).unwrap(), state);
    let old = &bytes[..bytes.len() - 4];
    let back = JointState::decode(old).unwrap();
    assert_eq!((back.seq, back.limited), (7, 0));
    assert!(JointState::decode(&old[..old.len() - 8]).is_err());
    let mut bytes = Vec::new();
    command.encode(&mut bytes);
    let back = arm_interfaces::JointCommand::decode(&bytes[..bytes.len() - 4]).unwrap();
    assert_eq!((back.seq, back.limited, back.tau), (9, 0, command.tau));
}
