//! The documentation in step with the code: every setting `twin config` prints is in
//! docs/parameters.md, every relative link of README.md and docs/ resolves, and no file cites a
//! document the repository does not hold.

use std::path::{Path, PathBuf};

use twin::sim::RunConfig;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn read(rel: &str) -> String {
    std::fs::read_to_string(root().join(rel)).unwrap_or_else(|e| panic!("{rel}: {e}"))
}

/// The dotted keys of a settings tree, as `--set` takes them.
fn keys(v: &toml::Value, prefix: &str, out: &mut Vec<String>) {
    if let Some(t) = v.as_table() {
        for (k, child) in t {
            let key = if prefix.is_empty() {
                k.clone()
            } else {
                format!("{prefix}.{k}")
            };
            if child.is_table() {
                keys(child, &key, out);
            } else {
                out.push(key);
            }
        }
    }
}

#[test]
fn every_setting_is_in_the_parameters_table() {
    let doc = read("docs/parameters.md");
    let mut all = Vec::new();
    keys(
        &toml::Value::try_from(RunConfig::default()).unwrap(),
        "",
        &mut all,
    );
    assert!(all.len() > 50, "{} keys", all.len());
    let missing: Vec<_> = all
        .iter()
        .filter(|k| !doc.contains(&format!("| `{k}` |")))
        .collect();
    assert!(
        missing.is_empty(),
        "not in docs/parameters.md (run scripts/parameters_table.py): {missing:?}"
    );
}

fn files_under(dir: &Path, ext: &[&str], out: &mut Vec<PathBuf>) {
    for e in std::fs::read_dir(dir).unwrap().flatten() {
        let p = e.path();
        if p.is_dir() {
            files_under(&p, ext, out);
        } else if p
            .extension()
            .and_then(|x| x.to_str())
            .is_some_and(|x| ext.contains(&x))
        {
            out.push(p);
        }
    }
}

#[test]
fn relative_links_of_the_docs_resolve() {
    let mut docs = vec![root().join("README.md"), root().join("CHANGELOG.md")];
    files_under(&root().join("docs"), &["md"], &mut docs);
    let mut broken = Vec::new();
    for file in &docs {
        let text = std::fs::read_to_string(file).unwrap();
        // [text](target) with a relative target (no scheme, not a pure anchor).
        for part in text.split("](").skip(1) {
            let Some(end) = part.find(')') else { continue };
            let target = &part[..end];
            if target.contains("://") || target.starts_with('#') || target.starts_with("mailto:") {
                continue;
            }
            let path = target.split('#').next().unwrap_or("");
            if !file.parent().unwrap().join(path).exists() {
                broken.push(format!("{}: {target}", file.display()));
            }
        }
    }
    assert!(broken.is_empty(), "broken links: {broken:#?}");
}

#[test]
fn no_file_cites_a_document_the_repository_does_not_hold() {
    let mut files = vec![root().join("README.md"), root().join("CHANGELOG.md")];
    for dir in ["src", "tests", "benches", "examples", "docs", "scripts"] {
        files_under(
            &root().join(dir),
            &["rs", "md", "py", "toml", "sh"],
            &mut files,
        );
    }
    let mut found = Vec::new();
    for f in &files {
        if f.ends_with("tests/docs.rs") {
            continue;
        }
        let text = std::fs::read_to_string(f).unwrap();
        for name in [
            "INTERFACE.md",
            "NOTES.md",
            "ARCHITECTURE.md",
            "WORLD-MODEL-NOTES.md",
        ] {
            if text.contains(name) {
                found.push(format!("{}: {name}", f.display()));
            }
        }
    }
    assert!(
        found.is_empty(),
        "citations of absent documents: {found:#?}"
    );
}
