//! Property test of the three parsers of user files (issue 22): the scenario parser
//! ([`Scenario::from_toml`], parse and validation), the URDF loader ([`urdf::load_str`]) and the
//! report's CSV reader ([`Table::parse`]). Each gets random bytes and random mutations of valid
//! files (every scenario under `scenarios/`, both URDFs the project ships, a small CSV in the
//! shape of `trajectory.csv`), and must return `Ok` or `Err`, never panic; an error is one line
//! with exit status 2, and an `Ok` scenario holds only finite numbers.
//!
//! [`CASES`] inputs per parser, 3 072 in all (a fifth random bytes, the rest mutations), from a
//! fixed seed so that every run tries the same inputs (`PROPTEST_RNG_SEED=N` tries others).
//! Measured in release on the 2-core machine: 0.9 s with one test thread, 0.5 s with three; 20
//! other seeds (61 440 inputs) passed too. Of the scenario inputs a third validate and an eighth
//! are refused by validation (the rest by the TOML parser); of the URDF inputs a third load and a
//! fifth are refused as a kinematic chain.

use std::path::Path;

use proptest::prelude::*;
use proptest::test_runner::{Config, RngSeed};
use twin::report::data::Table;
use twin::robot::urdf;
use twin::world::{Motion, Primitive, Scenario};

/// Inputs per generator and parser.
const CASES: u32 = 1024;

/// The run settings: [`CASES`] cases, a fixed seed unless `PROPTEST_RNG_SEED` is set, and no
/// regression files written into the source tree.
fn config() -> Config {
    let default = Config::default();
    Config {
        cases: CASES,
        failure_persistence: None,
        rng_seed: if std::env::var_os("PROPTEST_RNG_SEED").is_some() {
            default.rng_seed
        } else {
            RngSeed::Fixed(22)
        },
        ..default
    }
}

/// Every scenario file of the project.
const SCENARIOS: &[&str] = &[
    include_str!("../scenarios/circle.toml"),
    include_str!("../scenarios/cluttered.toml"),
    include_str!("../scenarios/dynamic.toml"),
    include_str!("../scenarios/sphere.toml"),
    include_str!("../scenarios/table.toml"),
    include_str!("../scenarios/test1.toml"),
    include_str!("../scenarios/test2.toml"),
    include_str!("../scenarios/heldout/crossing.toml"),
    include_str!("../scenarios/heldout/low_target.toml"),
    include_str!("../scenarios/heldout/random20.toml"),
    include_str!("../scenarios/heldout/shelf.toml"),
    include_str!("../scenarios/heldout/unseen_swing.toml"),
];

/// The URDFs the project ships.
const URDFS: &[&str] = &[
    include_str!("../assets/mycobot280.urdf"),
    include_str!("fixtures/vendor_style.urdf"),
];

/// A small CSV in the shape of `trajectory.csv` (an empty cell is NaN).
const CSVS: &[&str] = &["t_s,q1,q2,ee_x_m,true_clearance_m\n\
    0.00,0.3927,0.0,-0.0522,0.051\n\
    0.01,0.3930,-0.001,-0.0523,\n\
    0.02,0.3941,-0.004,-0.0525,0.049\n"];

/// Markup that parsers trip on, inserted by the mutations.
const SYNTAX: &[&str] = &[
    "\"",
    "'",
    "[",
    "]",
    "{",
    "}",
    "=",
    ",",
    "\n",
    "[[obstacles]]",
    "<",
    ">",
    "/>",
    "</",
    "<!--",
    "-->",
    "<![CDATA[",
    "]]>",
    "<?",
    "&#10;",
    "\u{0}",
    "\r",
    "é",
];

/// Numbers that validation trips on, put in place of a file's numbers.
const NUMBERS: &[&str] = &[
    "nan",
    "inf",
    "-inf",
    "1e308",
    "-1e308",
    "1e-320",
    "0",
    "-0",
    "0.0",
    "-1",
    "1e3",
    "0.5",
    "99999999999999999999",
    "18446744073709551615",
];

/// One edit of a file: its kind, where, how much, and bytes to put in.
#[derive(Clone, Debug)]
struct Edit {
    kind: u8,
    at: usize,
    len: usize,
    bytes: Vec<u8>,
}

/// An edit of kind `kinds` (see [`mutate`]).
fn edit(kinds: std::ops::Range<u8>) -> impl Strategy<Value = Edit> {
    (
        kinds,
        any::<usize>(),
        0usize..24,
        prop::collection::vec(any::<u8>(), 8),
    )
        .prop_map(|(kind, at, len, bytes)| Edit {
            kind,
            at,
            len,
            bytes,
        })
}

/// `seed` with `edits` applied, by kind: 0 deleting, 1 inserting random bytes, 2 inserting
/// markup, 3 overwriting a byte, 4 duplicating a slice, 5 truncating, 6 to 8 an odd number and
/// 9 a random one in place of one of the file's numbers, 10 duplicating a line.
fn mutate(seed: &str, edits: &[Edit]) -> String {
    let mut b = seed.as_bytes().to_vec();
    for e in edits {
        let at = if b.is_empty() {
            0
        } else {
            e.at % (b.len() + 1)
        };
        let end = (at + e.len).min(b.len());
        let token = SYNTAX[e.at % SYNTAX.len()].as_bytes();
        let random = f64::from_le_bytes(e.bytes[..8].try_into().unwrap_or_default()).to_string();
        let number = match e.kind {
            9 => random.as_bytes(),
            _ => NUMBERS[e.len % NUMBERS.len()].as_bytes(),
        };
        match e.kind {
            0 => {
                b.drain(at..end);
            }
            1 => {
                b.splice(at..at, e.bytes.iter().copied());
            }
            2 => {
                b.splice(at..at, token.iter().copied());
            }
            3 if at < b.len() => b[at] = e.bytes.first().copied().unwrap_or(b'x'),
            4 => {
                let slice = b[at..end].to_vec();
                b.splice(at..at, slice);
            }
            5 => b.truncate(at),
            10 => {
                // The line around `at`, twice.
                let s = b[..at]
                    .iter()
                    .rposition(|&c| c == b'\n')
                    .map_or(0, |k| k + 1);
                let n = b[at..]
                    .iter()
                    .position(|&c| c == b'\n')
                    .map_or(b.len(), |k| at + k + 1);
                let line = b[s..n].to_vec();
                b.splice(s..s, line);
            }
            _ => {
                // The number (with its sign) at or after `at`, replaced.
                let Some(s) = (at..b.len()).find(|&k| {
                    b[k].is_ascii_digit()
                        || (b[k] == b'-' && b.get(k + 1).is_some_and(u8::is_ascii_digit))
                }) else {
                    continue;
                };
                let n = 1 + b[s + 1..]
                    .iter()
                    .take_while(|c| c.is_ascii_digit() || matches!(c, b'.' | b'e' | b'-'))
                    .count();
                b.splice(s..s + n, number.iter().copied());
            }
        }
    }
    String::from_utf8_lossy(&b).into_owned()
}

/// Random text (a fifth of the inputs), one of `seeds` with any edits (two fifths) or with only
/// its numbers changed (two fifths: these get past the syntax and into validation).
fn input(seeds: &'static [&'static str]) -> impl Strategy<Value = String> {
    let edited = move |kinds: std::ops::Range<u8>| {
        (0..seeds.len(), prop::collection::vec(edit(kinds), 1..4))
            .prop_map(move |(i, edits)| mutate(seeds[i], &edits))
    };
    prop_oneof![
        1 => prop::collection::vec(any::<u8>(), 0..2048)
            .prop_map(|b| String::from_utf8_lossy(&b).into_owned()),
        2 => edited(0..11),
        2 => edited(6..10),
    ]
}

/// Every number a validated scenario holds.
fn numbers(s: &Scenario) -> Vec<f64> {
    let mut v: Vec<f64> = s.q_init.iter().copied().collect();
    v.extend(s.p_init.iter().chain(s.target.iter()));
    v.extend([s.ground_z, s.time_limit, s.prior_margin]);
    for o in &s.obstacles {
        v.extend(o.pose.to_homogeneous().iter());
        for p in &o.parts {
            v.extend(p.pose.to_homogeneous().iter());
            match &p.primitive {
                Primitive::Box { half_extents } => v.extend(half_extents.iter()),
                Primitive::Sphere { radius } => v.push(*radius),
                Primitive::Cylinder {
                    radius,
                    half_length,
                } => v.extend([*radius, *half_length]),
            }
        }
        match &o.motion {
            Motion::Static => {}
            Motion::Linear { velocity } => v.extend(velocity.iter()),
            Motion::BackAndForth { to, speed } => {
                v.extend(to.iter());
                v.push(*speed);
            }
        }
    }
    if let Some(r) = &s.random {
        v.extend(r.size);
        v.extend([
            r.arm_clearance,
            r.target_clearance,
            r.line_of_sight_clearance,
            r.min_height,
            r.gap,
        ]);
    }
    v
}

/// An error is bad input (status 2) told in one line.
fn one_line_bad_input(e: &twin::Error) -> std::result::Result<(), TestCaseError> {
    let m = e.to_string();
    prop_assert_eq!(e.exit_code(), 2, "{}", m);
    prop_assert!(
        !m.is_empty() && !m.chars().any(char::is_control),
        "not one plain line: {:?}",
        m
    );
    Ok(())
}

proptest! {
    #![proptest_config(config())]

    /// Scenario text: `Ok` with finite numbers only, or one line of bad input.
    #[test]
    fn the_scenario_parser_never_panics(text in input(SCENARIOS)) {
        match Scenario::from_toml(&text, "prop.toml") {
            Ok(s) => {
                let bad: Vec<f64> = numbers(&s).into_iter().filter(|x| !x.is_finite()).collect();
                prop_assert!(bad.is_empty(), "non-finite numbers {:?} in\n{}", bad, text);
            }
            Err(e) => one_line_bad_input(&e)?,
        }
    }

    /// URDF text: `Ok` or one line of bad input.
    #[test]
    fn the_urdf_loader_never_panics(text in input(URDFS)) {
        if let Err(e) = urdf::load_str(&text, "prop.urdf") {
            one_line_bad_input(&e)?;
        }
    }

    /// CSV text: `Ok` or one line of bad input.
    #[test]
    fn the_csv_reader_never_panics(text in input(CSVS)) {
        if let Err(e) = Table::parse(Path::new("prop.csv"), &text) {
            one_line_bad_input(&e)?;
        }
    }
}
