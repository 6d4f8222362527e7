//! Foxglove's well-known message schemas, JSON-encoded (schema encoding `jsonschema`, message
//! encoding `json`): the schemas' names and field names are Foxglove's (foxglove.SceneUpdate,
//! foxglove.FrameTransform, foxglove.Log), so Foxglove's 3D, Log and Plot panels recognise them.
//! The JSON Schemas here describe only the fields this recording writes. Messages are written as
//! text directly: numbers in Rust's shortest round-trip form, so a reader gets the traces' exact
//! values back.

use serde_json::{Value, json};
use std::fmt::Write;

fn num() -> Value {
    json!({"type": "number"})
}

fn object(title: &str, props: Value) -> Value {
    json!({"title": title, "type": "object", "properties": props})
}

fn time() -> Value {
    object(
        "time",
        json!({"sec": {"type": "integer", "minimum": 0}, "nsec": {"type": "integer", "minimum": 0, "maximum": 999_999_999}}),
    )
}

fn vector3(title: &str) -> Value {
    object(title, json!({"x": num(), "y": num(), "z": num()}))
}

fn quaternion() -> Value {
    object("foxglove.Quaternion", json!({"x": num(), "y": num(), "z": num(), "w": num()}))
}

fn pose() -> Value {
    object("foxglove.Pose", json!({"position": vector3("foxglove.Vector3"), "orientation": quaternion()}))
}

fn color() -> Value {
    object("foxglove.Color", json!({"r": num(), "g": num(), "b": num(), "a": num()}))
}

fn array(items: Value) -> Value {
    json!({"type": "array", "items": items})
}

/// `foxglove.SceneUpdate` with the primitives this recording uses: spheres, cubes, cylinders,
/// arrows and lines.
pub fn scene_update_schema() -> String {
    let sphere = object(
        "foxglove.SpherePrimitive",
        json!({"pose": pose(), "size": vector3("foxglove.Vector3"), "color": color()}),
    );
    let cube = object(
        "foxglove.CubePrimitive",
        json!({"pose": pose(), "size": vector3("foxglove.Vector3"), "color": color()}),
    );
    let cylinder = object(
        "foxglove.CylinderPrimitive",
        json!({"pose": pose(), "size": vector3("foxglove.Vector3"), "bottom_scale": num(), "top_scale": num(), "color": color()}),
    );
    let arrow = object(
        "foxglove.ArrowPrimitive",
        json!({"pose": pose(), "shaft_length": num(), "shaft_diameter": num(), "head_length": num(), "head_diameter": num(), "color": color()}),
    );
    let line = object(
        "foxglove.LinePrimitive",
        json!({"type": {"title": "foxglove.LineType", "type": "integer", "description": "0 LINE_STRIP, 1 LINE_LOOP, 2 LINE_LIST"},
               "pose": pose(), "thickness": num(), "scale_invariant": {"type": "boolean"},
               "points": array(vector3("foxglove.Point3")), "color": color(), "colors": array(color()),
               "indices": array(json!({"type": "integer", "minimum": 0}))}),
    );
    let entity = object(
        "foxglove.SceneEntity",
        json!({"timestamp": time(), "frame_id": {"type": "string"}, "id": {"type": "string"}, "lifetime": time(),
               "frame_locked": {"type": "boolean"}, "spheres": array(sphere), "cubes": array(cube),
               "cylinders": array(cylinder), "arrows": array(arrow), "lines": array(line)}),
    );
    let deletion = object(
        "foxglove.SceneEntityDeletion",
        json!({"timestamp": time(), "type": {"type": "integer", "description": "0 MATCHING_ID, 1 ALL"}, "id": {"type": "string"}}),
    );
    let schema = object("foxglove.SceneUpdate", json!({"deletions": array(deletion), "entities": array(entity)}));
    schema.to_string()
}

/// `foxglove.FrameTransform`.
pub fn frame_transform_schema() -> String {
    object(
        "foxglove.FrameTransform",
        json!({"timestamp": time(), "parent_frame_id": {"type": "string"}, "child_frame_id": {"type": "string"},
               "translation": vector3("foxglove.Vector3"), "rotation": quaternion()}),
    )
    .to_string()
}

/// `foxglove.Log`.
pub fn log_schema() -> String {
    object(
        "foxglove.Log",
        json!({"timestamp": time(), "level": {"type": "integer", "description": "1 DEBUG, 2 INFO, 3 WARNING, 4 ERROR, 5 FATAL"},
               "message": {"type": "string"}, "name": {"type": "string"}, "file": {"type": "string"},
               "line": {"type": "integer", "minimum": 0}}),
    )
    .to_string()
}

/// A flat message of numbers (a trace row): `t_s` then every column, for the Plot panel.
pub fn flat_schema(title: &str, columns: &[String]) -> String {
    let mut props = serde_json::Map::new();
    props.insert("t_s".into(), num());
    for c in columns {
        props.insert(c.clone(), num());
    }
    object(title, Value::Object(props)).to_string()
}

/// A flat message (see [`flat_schema`]): `{"t_s":<t_s>,"<name>":<value>,...}`, `t_s` as the
/// traces write it.
pub fn push_flat(out: &mut String, t_s: &str, cells: &[(&str, f64)]) {
    out.push_str("{\"t_s\":");
    out.push_str(t_s);
    for (name, v) in cells {
        out.push(',');
        push_str(out, name);
        out.push(':');
        push_num(out, *v);
    }
    out.push('}');
}

/// Appends a number as JSON: its shortest round-trip form (`null` if not finite, which JSON lacks).
pub fn push_num(out: &mut String, v: f64) {
    if v.is_finite() {
        out.push_str(ryu::Buffer::new().format_finite(v));
    } else {
        out.push_str("null");
    }
}

/// Appends a JSON string (escaping quotes, backslashes and control characters).
pub fn push_str(out: &mut String, s: &str) {
    out.push('"');
    for c in s.chars() {
        match c {
            '"' => out.push_str("\\\""),
            '\\' => out.push_str("\\\\"),
            c if (c as u32) < 0x20 => {
                let _ = write!(out, "\\u{:04x}", c as u32);
            }
            c => out.push(c),
        }
    }
    out.push('"');
}

/// `{"sec":..,"nsec":..}` of a time in nanoseconds.
pub fn push_time(out: &mut String, ns: u64) {
    out.push_str("{\"sec\":");
    out.push_str(itoa::Buffer::new().format(ns / 1_000_000_000));
    out.push_str(",\"nsec\":");
    out.push_str(itoa::Buffer::new().format(ns % 1_000_000_000));
    out.push('}');
}

/// `{"x":..,"y":..,"z":..}`.
pub fn push_vec3(out: &mut String, v: [f64; 3]) {
    for (k, (name, x)) in ["x", "y", "z"].iter().zip(v).enumerate() {
        out.push_str(if k == 0 { "{\"" } else { ",\"" });
        out.push_str(name);
        out.push_str("\":");
        push_num(out, x);
    }
    out.push('}');
}

/// `{"x":..,"y":..,"z":..,"w":..}` of a quaternion given as [x, y, z, w].
pub fn push_quat(out: &mut String, q: [f64; 4]) {
    out.push_str("{\"x\":");
    push_num(out, q[0]);
    out.push_str(",\"y\":");
    push_num(out, q[1]);
    out.push_str(",\"z\":");
    push_num(out, q[2]);
    out.push_str(",\"w\":");
    push_num(out, q[3]);
    out.push('}');
}

/// A pose: position and orientation.
pub fn push_pose(out: &mut String, p: [f64; 3], q: [f64; 4]) {
    out.push_str("{\"position\":");
    push_vec3(out, p);
    out.push_str(",\"orientation\":");
    push_quat(out, q);
    out.push('}');
}

/// A colour, components in 0..=1.
pub fn push_color(out: &mut String, c: [f64; 4]) {
    out.push_str("{\"r\":");
    push_num(out, c[0]);
    out.push_str(",\"g\":");
    push_num(out, c[1]);
    out.push_str(",\"b\":");
    push_num(out, c[2]);
    out.push_str(",\"a\":");
    push_num(out, c[3]);
    out.push('}');
}

/// A foxglove.FrameTransform `world` -> `uav<id>` at `ns`: translation `p`, rotation `q` [x, y, z, w].
pub fn push_frame_transform(out: &mut String, ns: u64, id: u16, p: [f64; 3], q: [f64; 4]) {
    out.push_str("{\"timestamp\":");
    push_time(out, ns);
    out.push_str(",\"parent_frame_id\":\"world\",\"child_frame_id\":\"uav");
    out.push_str(itoa::Buffer::new().format(id));
    out.push_str("\",\"translation\":");
    push_vec3(out, p);
    out.push_str(",\"rotation\":");
    push_quat(out, q);
    out.push('}');
}

/// The quaternion [x, y, z, w] of the body attitude from its ZYX Euler angles (the traces' roll,
/// pitch, yaw): R = Rz(yaw) Ry(pitch) Rx(roll).
pub fn quat_from_euler(roll: f64, pitch: f64, yaw: f64) -> [f64; 4] {
    let (sr, cr) = (roll / 2.0).sin_cos();
    let (sp, cp) = (pitch / 2.0).sin_cos();
    let (sy, cy) = (yaw / 2.0).sin_cos();
    [sr * cp * cy - cr * sp * sy, cr * sp * cy + sr * cp * sy, cr * cp * sy - sr * sp * cy, cr * cp * cy + sr * sp * sy]
}

/// The rotation [x, y, z, w] taking +x (an arrow's direction at identity) onto the unit vector `d`.
pub fn quat_from_x_to(d: [f64; 3]) -> [f64; 4] {
    // Half-way quaternion: (x × d, 1 + x·d), normalised; opposite to x: half a turn about z.
    let (w, x, y, z) = (1.0 + d[0], 0.0, -d[2], d[1]);
    let n = (w * w + x * x + y * y + z * z).sqrt();
    if n < 1e-9 { [0.0, 0.0, 1.0, 0.0] } else { [x / n, y / n, z / n, w / n] }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Rotates v by the quaternion q = [x, y, z, w].
    fn rotate(q: [f64; 4], v: [f64; 3]) -> [f64; 3] {
        let (u, w) = ([q[0], q[1], q[2]], q[3]);
        let cross = |a: [f64; 3], b: [f64; 3]| {
            [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
        };
        let t = cross(u, v).map(|c| 2.0 * c);
        let c = cross(u, t);
        [v[0] + w * t[0] + c[0], v[1] + w * t[1] + c[1], v[2] + w * t[2] + c[2]]
    }

    #[test]
    fn arrows_point_where_the_force_does() {
        for d in [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, -1.0], [-1.0, 0.0, 0.0], [0.6, 0.0, 0.8]] {
            let r = rotate(quat_from_x_to(d), [1.0, 0.0, 0.0]);
            assert!((0..3).all(|k| (r[k] - d[k]).abs() < 1e-12), "{d:?} -> {r:?}");
        }
    }

    #[test]
    fn euler_angles_compose_as_zyx() {
        // Yaw alone turns +x to +y; pitch alone turns +x to -z.
        let r = rotate(quat_from_euler(0.0, 0.0, std::f64::consts::FRAC_PI_2), [1.0, 0.0, 0.0]);
        assert!((r[1] - 1.0).abs() < 1e-12 && r[0].abs() < 1e-12);
        let r = rotate(quat_from_euler(0.0, std::f64::consts::FRAC_PI_2, 0.0), [1.0, 0.0, 0.0]);
        assert!((r[2] + 1.0).abs() < 1e-12);
        // Roll then pitch then yaw: the composition's +y image, against rotating step by step.
        let (ro, pi, ya) = (0.3, -0.2, 1.1);
        let q = quat_from_euler(ro, pi, ya);
        let step = rotate(
            quat_from_euler(0.0, 0.0, ya),
            rotate(quat_from_euler(0.0, pi, 0.0), rotate(quat_from_euler(ro, 0.0, 0.0), [0.0, 1.0, 0.0])),
        );
        let all = rotate(q, [0.0, 1.0, 0.0]);
        assert!((0..3).all(|k| (all[k] - step[k]).abs() < 1e-12), "{all:?} {step:?}");
    }

    #[test]
    fn written_json_parses_back_to_the_same_numbers() {
        let mut s = String::new();
        s.push('[');
        for (i, v) in [0.1, -1.0 / 3.0, 1e-300, 12345.678901234567, f64::NAN].iter().enumerate() {
            if i > 0 {
                s.push(',');
            }
            push_num(&mut s, *v);
        }
        s.push(',');
        push_str(&mut s, "a \"b\"\n\\");
        s.push(']');
        let back: Vec<Value> = serde_json::from_str(&s).unwrap();
        assert_eq!(back[1].as_f64().unwrap(), -1.0 / 3.0);
        assert_eq!(back[3].as_f64().unwrap(), 12345.678901234567);
        assert!(back[4].is_null());
        assert_eq!(back[5].as_str().unwrap(), "a \"b\"\n\\");
    }
}
