//! Foxglove's well-known message schemas in their JSON form (schema encoding `jsonschema`,
//! message encoding `json`), and the messages of a recording built to them.
//!
//! The schemas follow the field lists Foxglove publishes for each message
//! (<https://docs.foxglove.dev/docs/visualization/message-schemas/introduction>; the JSON Schema
//! files of `foxglove/foxglove-sdk`, `schemas/jsonschema/`): the same names, field names,
//! field types and enumeration values, written out here by small builders rather than copied.
//! Foxglove recognises a message by its schema name (`foxglove.SceneUpdate`, …); in JSON a
//! binary field (`PointCloud.data`) is a base64 string, marked `"contentEncoding": "base64"` in
//! the schema (<https://docs.foxglove.dev/docs/getting-started/custom/custom-schema-encodings>).
//! The twin's own series (`twin.Clearances`, `twin.Joints`) use the same conventions.
//!
//! Every message written sets every field of its schema (empty arrays included), so a reader
//! that does not fill in defaults still finds each one.

use nalgebra::{UnitQuaternion, Vector3};
use serde::Serialize;
use serde_json::{json, Map, Value};

use crate::render::mesh::Rgba;
use crate::robot::Iso;

/// Name of the root frame: the world (the arm's base sits at its origin).
pub const WORLD_FRAME: &str = "world";

// ---------------------------------------------------------------------------------------------
// Schema builders.

fn number(description: &str) -> Value {
    json!({ "type": "number", "description": description })
}

fn integer(description: &str) -> Value {
    json!({ "type": "integer", "minimum": 0, "description": description })
}

fn string(description: &str) -> Value {
    json!({ "type": "string", "description": description })
}

fn boolean(description: &str) -> Value {
    json!({ "type": "boolean", "description": description })
}

fn bytes(description: &str) -> Value {
    json!({ "type": "string", "contentEncoding": "base64", "description": description })
}

fn array(items: Value, description: &str) -> Value {
    json!({ "type": "array", "items": items, "description": description })
}

/// An object schema titled `title` with `properties`, every one required (as Foxglove's own
/// schemas list them).
fn object(title: &str, description: &str, properties: Vec<(&str, Value)>) -> Value {
    let required: Vec<&str> = properties.iter().map(|(k, _)| *k).collect();
    let mut props = Map::new();
    for (k, v) in properties {
        props.insert(k.into(), v);
    }
    json!({
        "title": title,
        "description": description,
        "type": "object",
        "properties": props,
        "required": required,
    })
}

/// An integer enumeration: `oneOf` constants with their names.
fn enumeration(title: &str, description: &str, values: &[(&str, u32)]) -> Value {
    let one_of: Vec<Value> = values
        .iter()
        .map(|(name, v)| json!({ "title": name, "const": v }))
        .collect();
    json!({ "title": title, "description": description, "oneOf": one_of })
}

fn time(description: &str) -> Value {
    json!({
        "type": "object",
        "title": "time",
        "properties": {
            "sec": { "type": "integer", "minimum": 0 },
            "nsec": { "type": "integer", "minimum": 0, "maximum": 999_999_999 },
        },
        "description": description,
    })
}

fn duration(description: &str) -> Value {
    json!({
        "type": "object",
        "title": "duration",
        "properties": {
            "sec": { "type": "integer" },
            "nsec": { "type": "integer", "minimum": 0, "maximum": 999_999_999 },
        },
        "description": description,
    })
}

fn vector3(description: &str) -> Value {
    object(
        "foxglove.Vector3",
        description,
        vec![
            ("x", number("x coordinate length")),
            ("y", number("y coordinate length")),
            ("z", number("z coordinate length")),
        ],
    )
}

fn point3(description: &str) -> Value {
    object(
        "foxglove.Point3",
        description,
        vec![
            ("x", number("x coordinate position")),
            ("y", number("y coordinate position")),
            ("z", number("z coordinate position")),
        ],
    )
}

fn quaternion(description: &str) -> Value {
    object(
        "foxglove.Quaternion",
        description,
        vec![
            ("x", number("x value")),
            ("y", number("y value")),
            ("z", number("z value")),
            ("w", number("w value")),
        ],
    )
}

fn pose(description: &str) -> Value {
    object(
        "foxglove.Pose",
        description,
        vec![
            ("position", vector3("Point denoting position in 3D space")),
            (
                "orientation",
                quaternion("Quaternion denoting orientation in 3D space"),
            ),
        ],
    )
}

fn color(description: &str) -> Value {
    object(
        "foxglove.Color",
        description,
        vec![
            ("r", number("Red value between 0 and 1")),
            ("g", number("Green value between 0 and 1")),
            ("b", number("Blue value between 0 and 1")),
            ("a", number("Alpha value between 0 and 1")),
        ],
    )
}

fn frame_transform(description: &str) -> Value {
    object(
        "foxglove.FrameTransform",
        description,
        vec![
            ("timestamp", time("Timestamp of transform")),
            ("parent_frame_id", string("Name of the parent frame")),
            ("child_frame_id", string("Name of the child frame")),
            (
                "translation",
                vector3("Translation component of the transform"),
            ),
            (
                "rotation",
                quaternion("Rotation component of the transform"),
            ),
        ],
    )
}

/// `foxglove.FrameTransforms`: an array of frame transforms.
pub fn frame_transforms_schema() -> Value {
    object(
        "foxglove.FrameTransforms",
        "An array of FrameTransform messages",
        vec![(
            "transforms",
            array(
                frame_transform("A transform between two reference frames in 3D space"),
                "Array of transforms",
            ),
        )],
    )
}

fn arrow_primitive() -> Value {
    object(
        "foxglove.ArrowPrimitive",
        "A primitive representing an arrow",
        vec![
            ("pose", pose("Position of the arrow's tail and orientation of the arrow. Identity orientation means the arrow points in the +x direction.")),
            ("shaft_length", number("Length of the arrow shaft")),
            ("shaft_diameter", number("Diameter of the arrow shaft")),
            ("head_length", number("Length of the arrow head")),
            ("head_diameter", number("Diameter of the arrow head")),
            ("color", color("Color of the arrow")),
        ],
    )
}

fn cube_primitive() -> Value {
    object(
        "foxglove.CubePrimitive",
        "A primitive representing a cube or rectangular prism",
        vec![
            (
                "pose",
                pose("Position of the center of the cube and orientation of the cube"),
            ),
            ("size", vector3("Size of the cube along each axis")),
            ("color", color("Color of the cube")),
        ],
    )
}

fn sphere_primitive() -> Value {
    object(
        "foxglove.SpherePrimitive",
        "A primitive representing a sphere or ellipsoid",
        vec![
            (
                "pose",
                pose("Position of the center of the sphere and orientation of the sphere"),
            ),
            (
                "size",
                vector3("Size (diameter) of the sphere along each axis"),
            ),
            ("color", color("Color of the sphere")),
        ],
    )
}

fn cylinder_primitive() -> Value {
    object(
        "foxglove.CylinderPrimitive",
        "A primitive representing a cylinder, elliptic cylinder, or truncated cone",
        vec![
            ("pose", pose("Position of the center of the cylinder and orientation of the cylinder. The flat face(s) are perpendicular to the z-axis.")),
            ("size", vector3("Size of the cylinder's bounding box")),
            ("bottom_scale", number("0-1, ratio of the diameter of the cylinder's bottom face (min z) to the bottom of the bounding box")),
            ("top_scale", number("0-1, ratio of the diameter of the cylinder's top face (max z) to the top of the bounding box")),
            ("color", color("Color of the cylinder")),
        ],
    )
}

fn line_primitive() -> Value {
    object(
        "foxglove.LinePrimitive",
        "A primitive representing a series of points connected by lines",
        vec![
            (
                "type",
                enumeration(
                    "foxglove.LineType",
                    "Drawing primitive to use for lines",
                    &[("LINE_STRIP", 0), ("LINE_LOOP", 1), ("LINE_LIST", 2)],
                ),
            ),
            ("pose", pose("Origin of lines relative to reference frame")),
            ("thickness", number("Line thickness")),
            ("scale_invariant", boolean("Indicates whether `thickness` is a fixed size in screen pixels (true), or specified in world coordinates and scales with distance from the camera (false)")),
            ("points", array(point3("A point representing a position in 3D space"), "Points along the line")),
            ("color", color("Solid color to use for the whole line. Ignored if `colors` is non-empty.")),
            ("colors", array(color("A color in RGBA format"), "Per-point colors (if non-empty, must have the same length as `points`).")),
            ("indices", array(json!({ "type": "integer", "minimum": 0 }), "Indices into the `points` and `colors` attribute arrays, which can be used to avoid duplicating attribute data. If omitted or empty, indexing will not be used.")),
        ],
    )
}

fn triangle_list_primitive() -> Value {
    object(
        "foxglove.TriangleListPrimitive",
        "A primitive representing a set of triangles or a surface tiled by triangles",
        vec![
            ("pose", pose("Origin of triangles relative to reference frame")),
            ("points", array(point3("A point representing a position in 3D space"), "Vertices to use for triangles, interpreted as a list of triples (0-1-2, 3-4-5, ...)")),
            ("color", color("Solid color to use for the whole shape. Ignored if `colors` is non-empty.")),
            ("colors", array(color("A color in RGBA format"), "Per-vertex colors (if specified, must have the same length as `points`).")),
            ("indices", array(json!({ "type": "integer", "minimum": 0 }), "Indices into the `points` and `colors` attribute arrays, which can be used to avoid duplicating attribute data. If omitted or empty, indexing will not be used.")),
        ],
    )
}

fn text_primitive() -> Value {
    object(
        "foxglove.TextPrimitive",
        "A primitive representing a text label",
        vec![
            ("pose", pose("Position of the center of the text box and orientation of the text. Identity orientation means the text is oriented in the xy-plane and flows from -x to +x.")),
            ("billboard", boolean("Whether the text should respect `pose.orientation` (false) or always face the camera (true)")),
            ("font_size", number("Font size (height of one line of text)")),
            ("scale_invariant", boolean("Indicates whether `font_size` is a fixed size in screen pixels (true), or specified in world coordinates and scales with distance from the camera (false)")),
            ("color", color("Color of the text")),
            ("text", string("Text")),
        ],
    )
}

fn model_primitive() -> Value {
    object(
        "foxglove.ModelPrimitive",
        "A primitive representing a 3D model file loaded from an external URL or embedded data",
        vec![
            ("pose", pose("Origin of model relative to reference frame")),
            ("scale", vector3("Scale factor to apply to the model along each axis")),
            ("color", color("Solid color to use for the whole model if `override_color` is true.")),
            ("override_color", boolean("Whether to use the color specified in `color` instead of any materials embedded in the original model.")),
            ("url", string("URL pointing to model file. One of `url` or `data` should be provided.")),
            ("media_type", string("[Media type](https://developer.mozilla.org/en-US/docs/Web/HTTP/Basics_of_HTTP/MIME_types) of embedded model (e.g. `model/gltf-binary`). Required if `data` is provided instead of `url`. Overrides the inferred media type if `url` is provided.")),
            ("data", bytes("Embedded model. One of `url` or `data` should be provided. If `data` is provided, `media_type` must be set to indicate the type of the data.")),
        ],
    )
}

fn key_value_pair() -> Value {
    object(
        "foxglove.KeyValuePair",
        "A key with its associated value",
        vec![("key", string("Key")), ("value", string("Value"))],
    )
}

fn scene_entity() -> Value {
    object(
        "foxglove.SceneEntity",
        "A visual element in a 3D scene. An entity may be composed of multiple primitives which all share the same frame of reference.",
        vec![
            ("timestamp", time("Timestamp of the entity")),
            ("frame_id", string("Frame of reference")),
            ("id", string("Identifier for the entity. A entity will replace any prior entity on the same topic with the same `id`.")),
            ("lifetime", duration("Length of time (relative to `timestamp`) after which the entity should be automatically removed. Zero value indicates the entity should remain visible until it is replaced or deleted.")),
            ("frame_locked", boolean("Whether the entity should keep its location in the fixed frame (false) or follow the frame specified in `frame_id` as it moves relative to the fixed frame (true)")),
            ("metadata", array(key_value_pair(), "Additional user-provided metadata associated with the entity. Keys must be unique.")),
            ("arrows", array(arrow_primitive(), "Arrow primitives")),
            ("cubes", array(cube_primitive(), "Cube primitives")),
            ("spheres", array(sphere_primitive(), "Sphere primitives")),
            ("cylinders", array(cylinder_primitive(), "Cylinder primitives")),
            ("lines", array(line_primitive(), "Line primitives")),
            ("triangles", array(triangle_list_primitive(), "Triangle list primitives")),
            ("texts", array(text_primitive(), "Text primitives")),
            ("models", array(model_primitive(), "Model primitives")),
        ],
    )
}

fn scene_entity_deletion() -> Value {
    object(
        "foxglove.SceneEntityDeletion",
        "Command to remove previously published entities",
        vec![
            ("timestamp", time("Timestamp of the deletion. Only matching entities earlier than this timestamp will be deleted.")),
            (
                "type",
                enumeration(
                    "foxglove.SceneEntityDeletionType",
                    "Type of deletion action to perform",
                    &[("MATCHING_ID", 0), ("ALL", 1)],
                ),
            ),
            ("id", string("Identifier which must match if `type` is `MATCHING_ID`.")),
        ],
    )
}

/// `foxglove.SceneUpdate`: entities to add or replace, and deletions.
pub fn scene_update_schema() -> Value {
    object(
        "foxglove.SceneUpdate",
        "An update to the entities displayed in a 3D scene",
        vec![
            (
                "deletions",
                array(scene_entity_deletion(), "Scene entities to delete"),
            ),
            (
                "entities",
                array(scene_entity(), "Scene entities to add or replace"),
            ),
        ],
    )
}

/// `foxglove.PointCloud`: packed points, base64 in JSON.
pub fn point_cloud_schema() -> Value {
    let numeric = enumeration(
        "foxglove.NumericType",
        "Type of data in the field. Integers are stored using little-endian byte order.",
        &[
            ("UNKNOWN", 0),
            ("UINT8", 1),
            ("INT8", 2),
            ("UINT16", 3),
            ("INT16", 4),
            ("UINT32", 5),
            ("INT32", 6),
            ("FLOAT32", 7),
            ("FLOAT64", 8),
        ],
    );
    let field = object(
        "foxglove.PackedElementField",
        "A field present within each element in a byte array of packed elements.",
        vec![
            ("name", string("Name of the field")),
            ("offset", integer("Byte offset from start of data buffer")),
            ("type", numeric),
        ],
    );
    object(
        "foxglove.PointCloud",
        "A collection of N-dimensional points, which may contain additional fields with information like normals, intensity, etc.",
        vec![
            ("timestamp", time("Timestamp of point cloud")),
            ("frame_id", string("Frame of reference")),
            ("pose", pose("The origin of the point cloud relative to the frame of reference")),
            ("point_stride", integer("Number of bytes between points in the `data`")),
            ("fields", array(field, "Fields in `data`. At least 2 coordinate fields from `x`, `y`, and `z` are required for each point's position; `red`, `green`, `blue`, and `alpha` are optional for customizing each point's color.")),
            ("data", bytes("Point data, interpreted using `fields`")),
        ],
    )
}

fn nullable_number(description: &str) -> Value {
    json!({ "type": ["number", "null"], "description": description })
}

fn joint_array(description: &str) -> Value {
    json!({
        "type": "array",
        "items": { "type": "number" },
        "minItems": 6,
        "maxItems": 6,
        "description": description,
    })
}

/// `twin.Clearances`: the evaluator's distances and the controller's perceived one, per step.
pub fn clearances_schema() -> Value {
    object(
        "twin.Clearances",
        "Distances of one control step of the twin (the row of trajectory.csv)",
        vec![
            ("timestamp", time("Simulated time at the end of the step")),
            ("true_clearance_m", nullable_number("True clearance from the arm to the obstacles and the ground [m]; negative: penetration (the evaluator's)")),
            ("true_self_clearance_m", nullable_number("True smallest distance between non-adjacent bodies [m]")),
            ("perceived_min_m", nullable_number("Smallest distance from an obstacle point the controller was given to its link segment [m]; null: none")),
            ("d_security_m", nullable_number("The planner's security distance d_s of the current segment [m]")),
        ],
    )
}

/// `twin.Joints`: measured q, q̇ and the commanded q̈ of one control step.
pub fn joints_schema() -> Value {
    object(
        "twin.Joints",
        "Joint state of one control step of the twin (the row of trajectory.csv)",
        vec![
            ("timestamp", time("Simulated time at the end of the step")),
            (
                "name",
                json!({ "type": "array", "items": { "type": "string" }, "description": "Joint names, from joint 1 (base) to joint 6" }),
            ),
            ("q", joint_array("Measured joint positions [rad]")),
            ("qd", joint_array("Measured joint velocities [rad/s]")),
            (
                "qdd",
                joint_array("The MPC's commanded joint accelerations [rad/s^2]"),
            ),
        ],
    )
}

// ---------------------------------------------------------------------------------------------
// Messages: typed, serialised straight to JSON (no intermediate `Value`, as the loop writes
// several every step).

/// Whole nanoseconds of `t` seconds (negative times clamp to 0).
pub fn nanos(t: f64) -> u64 {
    (t.max(0.0) * 1e9).round() as u64
}

/// A `time` (or a `duration`): seconds and nanoseconds.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct Time {
    /// Whole seconds.
    pub sec: u64,
    /// Nanoseconds, 0 … 999 999 999.
    pub nsec: u32,
}

impl Time {
    /// `t` seconds.
    pub fn of(t: f64) -> Time {
        let ns = nanos(t);
        Time {
            sec: ns / 1_000_000_000,
            nsec: (ns % 1_000_000_000) as u32,
        }
    }
}

/// A `foxglove.Vector3` or `foxglove.Point3`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct Xyz {
    /// x.
    pub x: f64,
    /// y.
    pub y: f64,
    /// z.
    pub z: f64,
}

impl Xyz {
    /// `v` as it is.
    pub fn of(v: &Vector3<f64>) -> Xyz {
        Xyz {
            x: v.x,
            y: v.y,
            z: v.z,
        }
    }

    /// `v` on [`POINT_GRID`].
    pub fn grid(v: &Vector3<f64>) -> Xyz {
        let r = |c: f64| (c / POINT_GRID).round() * POINT_GRID;
        Xyz {
            x: r(v.x),
            y: r(v.y),
            z: r(v.z),
        }
    }
}

/// Line and triangle vertices are written to this grid [m] (shorter JSON, far below what a
/// drawing shows).
pub const POINT_GRID: f64 = 1e-6;

/// LiDAR returns are written to this grid [m] (2⁻¹⁰ m, 0.98 mm: the low bits of each float32
/// are zero, so a cloud compresses to half its size; the readings themselves are quantised to
/// `lidar.d_res`, 1 cm by default).
pub const CLOUD_GRID: f64 = 1.0 / 1024.0;

/// A `foxglove.Quaternion`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Quat {
    /// x.
    pub x: f64,
    /// y.
    pub y: f64,
    /// z.
    pub z: f64,
    /// w.
    pub w: f64,
}

/// A `foxglove.Pose`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Pose {
    /// Position.
    pub position: Xyz,
    /// Orientation.
    pub orientation: Quat,
}

impl Pose {
    /// The pose of an isometry.
    pub fn of(iso: &Iso) -> Pose {
        let (position, orientation) = parts(iso);
        Pose {
            position,
            orientation,
        }
    }

    /// The identity.
    pub fn identity() -> Pose {
        Pose::of(&Iso::identity())
    }
}

fn parts(iso: &Iso) -> (Xyz, Quat) {
    let q = UnitQuaternion::from_rotation_matrix(&iso.rotation);
    (
        Xyz::of(&iso.translation.vector),
        Quat {
            x: q.i,
            y: q.j,
            z: q.k,
            w: q.w,
        },
    )
}

/// A `foxglove.Color`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Color {
    /// Red, 0 … 1.
    pub r: f32,
    /// Green.
    pub g: f32,
    /// Blue.
    pub b: f32,
    /// Alpha.
    pub a: f32,
}

impl From<Rgba> for Color {
    fn from(c: Rgba) -> Color {
        Color {
            r: c[0],
            g: c[1],
            b: c[2],
            a: c[3],
        }
    }
}

/// A `foxglove.FrameTransform`.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct FrameTransform<'a> {
    /// Time of the transform.
    pub timestamp: Time,
    /// Parent frame.
    pub parent_frame_id: &'a str,
    /// Child frame.
    pub child_frame_id: &'a str,
    /// Translation, parent to child.
    pub translation: Xyz,
    /// Rotation, parent to child.
    pub rotation: Quat,
}

impl<'a> FrameTransform<'a> {
    /// The pose `iso` of `child` in `parent` at time `t`.
    pub fn new(t: f64, parent: &'a str, child: &'a str, iso: &Iso) -> FrameTransform<'a> {
        let (translation, rotation) = parts(iso);
        FrameTransform {
            timestamp: Time::of(t),
            parent_frame_id: parent,
            child_frame_id: child,
            translation,
            rotation,
        }
    }
}

/// A `foxglove.FrameTransforms`.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct FrameTransforms<'a> {
    /// The transforms.
    pub transforms: Vec<FrameTransform<'a>>,
}

/// A `foxglove.KeyValuePair`.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct KeyValue {
    /// Key.
    pub key: String,
    /// Value.
    pub value: String,
}

/// A `foxglove.CubePrimitive`.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Cube {
    /// Centre and orientation.
    pub pose: Pose,
    /// Full edge lengths [m].
    pub size: Xyz,
    /// Colour.
    pub color: Color,
}

/// A `foxglove.SpherePrimitive`.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Sphere {
    /// Centre.
    pub pose: Pose,
    /// Diameters along each axis [m].
    pub size: Xyz,
    /// Colour.
    pub color: Color,
}

/// A `foxglove.CylinderPrimitive`.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Cylinder {
    /// Centre and orientation (the axis along local z).
    pub pose: Pose,
    /// Size of the bounding box [m].
    pub size: Xyz,
    /// Ratio of the bottom face's diameter to the box's.
    pub bottom_scale: f64,
    /// Ratio of the top face's diameter to the box's.
    pub top_scale: f64,
    /// Colour.
    pub color: Color,
}

/// A `foxglove.LinePrimitive`.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Line {
    /// `foxglove.LineType`: 0 strip, 1 loop, 2 list.
    #[serde(rename = "type")]
    pub kind: u32,
    /// Origin of the points.
    pub pose: Pose,
    /// Thickness (pixels when `scale_invariant`).
    pub thickness: f64,
    /// Whether `thickness` is in screen pixels.
    pub scale_invariant: bool,
    /// Points.
    pub points: Vec<Xyz>,
    /// Colour.
    pub color: Color,
    /// Per-point colours (none).
    pub colors: Vec<Color>,
    /// Indices into `points` (empty: in order).
    pub indices: Vec<u32>,
}

/// A `foxglove.TriangleListPrimitive`.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct TriangleList {
    /// Origin of the points.
    pub pose: Pose,
    /// Vertices.
    pub points: Vec<Xyz>,
    /// Colour.
    pub color: Color,
    /// Per-vertex colours (none).
    pub colors: Vec<Color>,
    /// Triangles as triples of indices into `points`.
    pub indices: Vec<u32>,
}

/// A `foxglove.SceneEntity`: every primitive array present (those the twin never uses empty).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Entity {
    /// Time of the entity.
    pub timestamp: Time,
    /// Frame the primitives are posed in.
    pub frame_id: String,
    /// Identifier (an entity replaces an earlier one of the same id on its topic).
    pub id: String,
    /// Zero: until replaced.
    pub lifetime: Time,
    /// Whether the entity follows `frame_id` as it moves.
    pub frame_locked: bool,
    /// Key-value metadata.
    pub metadata: Vec<KeyValue>,
    /// Arrow primitives (none).
    pub arrows: [(); 0],
    /// Cube primitives.
    pub cubes: Vec<Cube>,
    /// Sphere primitives.
    pub spheres: Vec<Sphere>,
    /// Cylinder primitives.
    pub cylinders: Vec<Cylinder>,
    /// Line primitives.
    pub lines: Vec<Line>,
    /// Triangle list primitives.
    pub triangles: Vec<TriangleList>,
    /// Text primitives (none).
    pub texts: [(); 0],
    /// Model primitives (none).
    pub models: [(); 0],
}

impl Entity {
    /// An empty entity `id` in `frame_id` at time `t`.
    pub fn new(t: f64, frame_id: &str, id: &str) -> Entity {
        Entity {
            timestamp: Time::of(t),
            frame_id: frame_id.into(),
            id: id.into(),
            lifetime: Time::default(),
            frame_locked: false,
            metadata: Vec::new(),
            arrows: [],
            cubes: Vec::new(),
            spheres: Vec::new(),
            cylinders: Vec::new(),
            lines: Vec::new(),
            triangles: Vec::new(),
            texts: [],
            models: [],
        }
    }

    /// Adds a metadata pair.
    pub fn meta(&mut self, key: &str, value: impl Into<String>) {
        self.metadata.push(KeyValue {
            key: key.into(),
            value: value.into(),
        });
    }
}

/// A `foxglove.SceneUpdate` without deletions.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct SceneUpdate {
    /// Deletions (none: every message replaces its entities by id).
    pub deletions: [(); 0],
    /// Entities to add or replace.
    pub entities: Vec<Entity>,
}

impl SceneUpdate {
    /// An update of `entities`.
    pub fn of(entities: Vec<Entity>) -> SceneUpdate {
        SceneUpdate {
            deletions: [],
            entities,
        }
    }
}

/// A cube of full edge lengths `size`.
pub fn cube(pose: &Iso, size: &Vector3<f64>, c: Rgba) -> Cube {
    Cube {
        pose: Pose::of(pose),
        size: Xyz::of(size),
        color: c.into(),
    }
}

/// A sphere of `radius` centred at `center`.
pub fn sphere(center: &Vector3<f64>, radius: f64, c: Rgba) -> Sphere {
    let d = 2.0 * radius;
    Sphere {
        pose: Pose::of(&Iso::translation(center.x, center.y, center.z)),
        size: Xyz { x: d, y: d, z: d },
        color: c.into(),
    }
}

/// A cylinder along the local z axis of `pose`.
pub fn cylinder(pose: &Iso, radius: f64, half_length: f64, c: Rgba) -> Cylinder {
    let d = 2.0 * radius;
    Cylinder {
        pose: Pose::of(pose),
        size: Xyz {
            x: d,
            y: d,
            z: 2.0 * half_length,
        },
        bottom_scale: 1.0,
        top_scale: 1.0,
        color: c.into(),
    }
}

/// `foxglove.LineType`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LineType {
    /// 0-1, 1-2, …
    Strip = 0,
    /// 0-1, 2-3, …
    List = 2,
}

/// A line `px` screen pixels wide through `points` (on [`POINT_GRID`]; indexed when `indices`
/// is not empty).
pub fn line(kind: LineType, points: &[Vector3<f64>], indices: Vec<u32>, px: f64, c: Rgba) -> Line {
    Line {
        kind: kind as u32,
        pose: Pose::identity(),
        thickness: px,
        scale_invariant: true,
        points: points.iter().map(Xyz::grid).collect(),
        color: c.into(),
        colors: Vec::new(),
        indices,
    }
}

/// A triangle list over `points` (on [`POINT_GRID`]), triangles `indices` (triples).
pub fn triangles(points: &[Vector3<f64>], indices: Vec<u32>, c: Rgba) -> TriangleList {
    TriangleList {
        pose: Pose::identity(),
        points: points.iter().map(Xyz::grid).collect(),
        color: c.into(),
        colors: Vec::new(),
        indices,
    }
}

/// A `foxglove.PackedElementField`.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct PackedField {
    /// Name.
    pub name: &'static str,
    /// Byte offset in a point.
    pub offset: u32,
    /// `foxglove.NumericType` (7: FLOAT32).
    #[serde(rename = "type")]
    pub kind: u32,
}

/// A `foxglove.PointCloud`.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct PointCloud<'a> {
    /// Time of the cloud.
    pub timestamp: Time,
    /// Frame of the points.
    pub frame_id: &'a str,
    /// Origin of the points in the frame.
    pub pose: Pose,
    /// Bytes per point.
    pub point_stride: u32,
    /// The fields of a point.
    pub fields: [PackedField; 3],
    /// The points, base64.
    pub data: String,
}

/// The cloud of `points` in `frame_id` at time `t`: float32 x, y, z (on [`CLOUD_GRID`]), 12
/// bytes a point, little-endian, base64.
pub fn point_cloud<'a, 'p>(
    t: f64,
    frame_id: &'a str,
    points: impl Iterator<Item = &'p Vector3<f64>>,
) -> PointCloud<'a> {
    let mut data = Vec::new();
    for p in points {
        for v in [p.x, p.y, p.z] {
            let v = (v / CLOUD_GRID).round() * CLOUD_GRID;
            data.extend_from_slice(&(v as f32).to_le_bytes());
        }
    }
    let field = |name, offset| PackedField {
        name,
        offset,
        kind: 7,
    };
    PointCloud {
        timestamp: Time::of(t),
        frame_id,
        pose: Pose::identity(),
        point_stride: 12,
        fields: [field("x", 0), field("y", 4), field("z", 8)],
        data: base64(&data),
    }
}

/// A `twin.Clearances`.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Clearances {
    /// Time at the end of the step.
    pub timestamp: Time,
    /// True clearance [m] (null when not finite).
    pub true_clearance_m: Option<f64>,
    /// True self clearance [m].
    pub true_self_clearance_m: Option<f64>,
    /// Perceived smallest distance [m] (null: none).
    pub perceived_min_m: Option<f64>,
    /// The segment's d_s [m].
    pub d_security_m: Option<f64>,
}

/// A `twin.Joints`.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Joints<'a> {
    /// Time at the end of the step.
    pub timestamp: Time,
    /// Joint names.
    pub name: &'a [String],
    /// Positions [rad].
    pub q: [f64; 6],
    /// Velocities [rad/s].
    pub qd: [f64; 6],
    /// Commanded accelerations [rad/s²].
    pub qdd: [f64; 6],
}

/// `v` when finite.
pub fn finite(v: f64) -> Option<f64> {
    v.is_finite().then_some(v)
}

/// Standard base64 (RFC 4648, with padding).
pub fn base64(data: &[u8]) -> String {
    const ALPHABET: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    let mut out = String::with_capacity(data.len().div_ceil(3) * 4);
    for chunk in data.chunks(3) {
        let b = [
            chunk[0],
            chunk.get(1).copied().unwrap_or(0),
            chunk.get(2).copied().unwrap_or(0),
        ];
        let n = (u32::from(b[0]) << 16) | (u32::from(b[1]) << 8) | u32::from(b[2]);
        for (i, shift) in [18, 12, 6, 0].into_iter().enumerate() {
            if i <= chunk.len() {
                out.push(ALPHABET[((n >> shift) & 63) as usize] as char);
            } else {
                out.push('=');
            }
        }
    }
    out
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// A message as a JSON value, whatever its type.
    pub(crate) mod erased {
        /// Serialisable to a `serde_json::Value`.
        pub trait Ser {
            /// The value.
            fn value(&self) -> serde_json::Value;
        }
        impl<T: serde::Serialize> Ser for T {
            fn value(&self) -> serde_json::Value {
                serde_json::to_value(self).unwrap()
            }
        }
    }

    #[test]
    fn base64_matches_rfc_4648_vectors() {
        for (raw, enc) in [
            ("", ""),
            ("f", "Zg=="),
            ("fo", "Zm8="),
            ("foo", "Zm9v"),
            ("foob", "Zm9vYg=="),
            ("fooba", "Zm9vYmE="),
            ("foobar", "Zm9vYmFy"),
        ] {
            assert_eq!(base64(raw.as_bytes()), enc, "{raw}");
        }
        assert_eq!(base64(&[0xfb, 0xff]), "+/8=");
    }

    #[test]
    fn times_split_seconds_and_nanoseconds() {
        let t = |s| serde_json::to_value(Time::of(s)).unwrap();
        assert_eq!(t(1.25), json!({ "sec": 1, "nsec": 250_000_000 }));
        assert_eq!(t(0.01), json!({ "sec": 0, "nsec": 10_000_000 }));
        assert_eq!(t(-1.0), json!({ "sec": 0, "nsec": 0 }));
    }

    /// Whether `v` fits `schema`: the types, the enumeration constants, and no field the schema
    /// does not name (the check the recorder's messages are held to).
    pub(crate) fn conforms(v: &Value, schema: &Value, path: &str) -> Result<(), String> {
        if let Some(one_of) = schema.get("oneOf").and_then(Value::as_array) {
            return if one_of.iter().any(|c| c.get("const") == Some(v)) {
                Ok(())
            } else {
                Err(format!(
                    "{path}: {v} is none of the enumeration's constants"
                ))
            };
        }
        let types: Vec<&str> = match schema.get("type") {
            Some(Value::String(s)) => vec![s.as_str()],
            Some(Value::Array(a)) => a.iter().filter_map(Value::as_str).collect(),
            _ => return Err(format!("{path}: schema without a type")),
        };
        let fits = |t: &str| match t {
            "object" => v.is_object(),
            "array" => v.is_array(),
            "number" => v.is_number(),
            "integer" => v.is_u64() || v.is_i64(),
            "string" => v.is_string(),
            "boolean" => v.is_boolean(),
            "null" => v.is_null(),
            _ => false,
        };
        if !types.iter().any(|t| fits(t)) {
            return Err(format!("{path}: {v} is not of type {types:?}"));
        }
        if let (Some(o), Some(props)) = (v.as_object(), schema.get("properties")) {
            for (k, child) in o {
                let s = props
                    .get(k)
                    .ok_or_else(|| format!("{path}.{k}: not in the schema"))?;
                conforms(child, s, &format!("{path}.{k}"))?;
            }
        }
        if let (Some(a), Some(items)) = (v.as_array(), schema.get("items")) {
            for (i, child) in a.iter().enumerate() {
                conforms(child, items, &format!("{path}[{i}]"))?;
            }
        }
        Ok(())
    }

    /// Every field of `schema`'s objects is set in `v` (the messages set them all), and each
    /// object schema but `time` requires every field it names.
    pub(crate) fn complete(v: &Value, schema: &Value, path: &str) -> Result<(), String> {
        if let (Some(o), Some(props)) = (
            v.as_object(),
            schema.get("properties").and_then(Value::as_object),
        ) {
            let required: Vec<&str> = schema
                .get("required")
                .and_then(Value::as_array)
                .map(|r| r.iter().filter_map(Value::as_str).collect())
                .unwrap_or_default();
            let timeish = matches!(
                schema.get("title").and_then(Value::as_str),
                Some("time" | "duration")
            );
            if !timeish && required.len() != props.len() {
                return Err(format!(
                    "{path}: required {required:?} is not every property"
                ));
            }
            for (k, s) in props {
                let child = o
                    .get(k)
                    .ok_or_else(|| format!("{path}.{k}: missing from the message"))?;
                complete(child, s, &format!("{path}.{k}"))?;
            }
        }
        if let (Some(a), Some(items)) = (v.as_array(), schema.get("items")) {
            for (i, child) in a.iter().enumerate() {
                complete(child, items, &format!("{path}[{i}]"))?;
            }
        }
        Ok(())
    }

    #[test]
    fn the_builders_fill_every_field_of_their_schemas() {
        let iso = Iso::translation(0.1, 0.2, 0.3);
        let c = [0.1, 0.2, 0.3, 0.4];
        let mut e = Entity::new(1.0, "world", "e");
        e.meta("k", "v");
        e.cubes.push(cube(&iso, &Vector3::new(0.1, 0.2, 0.3), c));
        e.spheres.push(sphere(&Vector3::zeros(), 0.1, c));
        e.cylinders.push(cylinder(&iso, 0.1, 0.2, c));
        e.lines.push(line(
            LineType::List,
            &[Vector3::zeros(); 2],
            vec![0, 1],
            1.5,
            c,
        ));
        e.triangles
            .push(triangles(&[Vector3::zeros(); 3], vec![0, 1, 2], c));
        let pts = [Vector3::new(1.0, 2.0, 3.0)];
        let names: Vec<String> = (1..=6).map(|j| format!("j{j}")).collect();
        let v = |m: &dyn erased::Ser| m.value();
        let cases = [
            (v(&SceneUpdate::of(vec![e])), scene_update_schema()),
            (
                v(&point_cloud(1.0, "world", pts.iter())),
                point_cloud_schema(),
            ),
            (
                v(&FrameTransforms {
                    transforms: vec![FrameTransform::new(1.0, "world", "base", &iso)],
                }),
                frame_transforms_schema(),
            ),
            (
                v(&Clearances {
                    timestamp: Time::of(1.0),
                    true_clearance_m: Some(0.1),
                    true_self_clearance_m: Some(0.2),
                    perceived_min_m: None,
                    d_security_m: Some(0.01),
                }),
                clearances_schema(),
            ),
            (
                v(&Joints {
                    timestamp: Time::of(1.0),
                    name: &names,
                    q: [0.0; 6],
                    qd: [0.0; 6],
                    qdd: [0.0; 6],
                }),
                joints_schema(),
            ),
        ];
        for (msg, schema) in &cases {
            conforms(msg, schema, "msg").unwrap();
            complete(msg, schema, "msg").unwrap();
        }
        let data = cases[1].0["data"].as_str().unwrap();
        // 1, 2 and 3 lie on the cloud's grid.
        assert_eq!(
            data,
            base64(&[1f32, 2.0, 3.0].map(f32::to_le_bytes).concat())
        );
    }
}
