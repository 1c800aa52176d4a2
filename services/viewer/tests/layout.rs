//! The shipped Foxglove layout (`launch/foxglove/layout.json`) reads only topics the viewer
//! serves and fields their schemas have, so a renamed field breaks this test, not the panels.

use arm_interfaces::{
    Diagnostics, JointCommand, JointState, OperatorRequest, PlannerStatus, Trajectory,
};
use arm_recording::Recordable;
use arm_viewer::derived::{DesiredSample, TrackingError};
use arm_viewer::service::{FRAMES, SCENE};
use std::collections::BTreeMap;

/// Every CDR topic the viewer serves, with the field names of its schema.
fn served() -> BTreeMap<&'static str, Vec<String>> {
    fn fields<T: Recordable>() -> (&'static str, Vec<String>) {
        let mut nested = Vec::new();
        let names = T::definition(&mut nested)
            .lines()
            .filter_map(|l| l.split_whitespace().nth(1).map(str::to_string))
            .collect();
        (T::TOPIC, names)
    }
    BTreeMap::from([
        fields::<JointState>(),
        fields::<JointCommand>(),
        fields::<Trajectory>(),
        fields::<PlannerStatus>(),
        fields::<Diagnostics>(),
        fields::<OperatorRequest>(),
        fields::<DesiredSample>(),
        fields::<TrackingError>(),
    ])
}

/// Every `value` of a plot path and every `topicPath` in the layout.
fn paths(v: &serde_json::Value, out: &mut Vec<String>) {
    match v {
        serde_json::Value::Object(m) => {
            for (k, x) in m {
                match (k.as_str(), x) {
                    ("value" | "topicPath", serde_json::Value::String(s)) => out.push(s.clone()),
                    _ => paths(x, out),
                }
            }
        }
        serde_json::Value::Array(a) => a.iter().for_each(|x| paths(x, out)),
        _ => {}
    }
}

fn layout() -> serde_json::Value {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../launch/foxglove/layout.json"
    );
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

#[test]
fn every_plotted_path_names_a_served_topic_and_a_field_of_its_schema() {
    let served = served();
    let mut all = Vec::new();
    paths(&layout(), &mut all);
    assert!(all.len() > 20, "{all:?}");
    for p in &all {
        let topic_end = p.find(['.', '{']).unwrap_or(p.len());
        let (topic, rest) = p.split_at(topic_end);
        let fields = served
            .get(topic)
            .unwrap_or_else(|| panic!("'{p}': topic '{topic}' is not served"));
        if let Some(field) = rest.strip_prefix('.') {
            let name = field.split(['[', '.', '{']).next().unwrap();
            assert!(
                fields.iter().any(|f| f == name),
                "'{p}': no field '{name}' in {fields:?}"
            );
        }
    }
}

#[test]
fn the_3d_panel_shows_the_scene_and_follows_the_base_frame() {
    let l = layout();
    let panel = &l["configById"]["3D!arm"];
    assert_eq!(panel["followTf"], arm_viewer::scene::BASE_FRAME);
    for t in [SCENE, FRAMES] {
        assert_eq!(panel["topics"][t]["visible"], true, "{t}");
    }
}
