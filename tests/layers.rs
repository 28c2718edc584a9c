//! The layer order of the library: each module imports only modules of the layers below it, and
//! modules of one layer do not import each other. Read from the `crate::...` paths of every file
//! under src/ (test-only code and comments left out), so an upward import fails here, naming the
//! file and the line.

use std::path::{Path, PathBuf};

/// Top first. `cli` (in the binary, src/main.rs and src/cli/) is above them all and not listed:
/// the library cannot name it.
const LAYERS: &[&[&str]] = &[
    &["sim"],
    &["flight", "view"],
    &["telemetry"],
    &["config"],
    &["record"],
    &["capture"],
    &["sync"],
    &["training"],
    &["truth", "output"],
    &["tracking"],
    &["frames"],
    &["control"],
    &["geometry", "vision", "icount", "os"],
];

/// Modules re-exported at the crate's root under another name (lib.rs `pub use`).
const ALIASES: &[(&str, &str)] = &[("recording", "frames")];

fn canonical(module: &str) -> &str {
    ALIASES
        .iter()
        .find_map(|(alias, m)| (*alias == module).then_some(*m))
        .unwrap_or(module)
}

fn layer_of(module: &str) -> Option<usize> {
    let module = canonical(module);
    LAYERS.iter().position(|l| l.contains(&module))
}

/// The library's top-level module a file under src/ belongs to (`None`: the binary's files).
fn module_of(rel: &Path) -> Option<String> {
    let first = rel.components().next()?.as_os_str().to_str()?;
    let name = first.strip_suffix(".rs").unwrap_or(first);
    (!matches!(name, "main" | "cli" | "lib")).then(|| name.to_string())
}

/// Files that only tests compile (`#[cfg(test)] mod tests;` and the like).
fn test_only_file(rel: &Path) -> bool {
    let stem = rel.file_stem().and_then(|s| s.to_str()).unwrap_or("");
    stem == "tests" || stem.ends_with("_tests")
}

/// The source without comment lines and without `#[cfg(test)]` modules written inline.
fn product_code(src: &str) -> Vec<(usize, String)> {
    let mut out = Vec::new();
    let mut lines = src.lines().enumerate().peekable();
    while let Some((n, line)) = lines.next() {
        let t = line.trim_start();
        if t.starts_with("//") {
            continue;
        }
        if t.starts_with("#[cfg(test)]") {
            let opens_module = lines.peek().is_some_and(|(_, next)| {
                next.trim_start().starts_with("mod ") && next.contains('{')
            });
            if opens_module {
                skip_block(&mut lines);
            }
            continue;
        }
        let mut statement = line.to_string();
        // A `use crate::{...}` group over several lines is read as one.
        while statement.contains("crate::{")
            && statement.matches('{').count() > statement.matches('}').count()
        {
            match lines.next() {
                Some((_, more)) => statement.push_str(more),
                None => break,
            }
        }
        out.push((n + 1, statement));
    }
    out
}

/// Skips lines up to the brace that closes the block opened on the next line.
fn skip_block<'a>(lines: &mut impl Iterator<Item = (usize, &'a str)>) {
    let mut depth = 0i64;
    for (_, line) in lines {
        depth += line.matches('{').count() as i64 - line.matches('}').count() as i64;
        if depth <= 0 {
            return;
        }
    }
}

/// The top-level modules a line names through `crate::` (`crate::a::x`, `crate::{a::x, b}`).
fn named_modules(line: &str) -> Vec<String> {
    let mut out = Vec::new();
    let mut rest = line;
    while let Some(i) = rest.find("crate::") {
        rest = &rest[i + "crate::".len()..];
        if let Some(group) = rest.strip_prefix('{') {
            out.extend(group_items(group));
        } else {
            let name: String = rest
                .chars()
                .take_while(|c| c.is_ascii_alphanumeric() || *c == '_')
                .collect();
            if !name.is_empty() {
                out.push(name);
            }
        }
    }
    out
}

/// The first path segment of each item of `a::x, b::{y, z}, c}` (up to the group's closing brace).
fn group_items(group: &str) -> Vec<String> {
    let mut items = Vec::new();
    let mut depth = 0;
    let mut current = String::new();
    for c in group.chars() {
        match c {
            '{' => depth += 1,
            '}' if depth == 0 => break,
            '}' => depth -= 1,
            ',' if depth == 0 => items.push(std::mem::take(&mut current)),
            _ => current.push(c),
        }
    }
    items.push(current);
    items
        .iter()
        .map(|i| {
            i.trim()
                .chars()
                .take_while(|c| c.is_ascii_alphanumeric() || *c == '_')
                .collect::<String>()
        })
        .filter(|n| !n.is_empty() && n != "self")
        .collect()
}

/// Every import of `module`'s file that is not to a layer below it, as `file:line: a -> b`.
fn violations(rel: &Path, module: &str, src: &str) -> Vec<String> {
    let Some(own) = layer_of(module) else {
        return vec![format!(
            "{}: module `{module}` is in no layer of LAYERS",
            rel.display()
        )];
    };
    let mut out = Vec::new();
    for (n, line) in product_code(src) {
        for target in named_modules(&line) {
            if canonical(&target) == module {
                continue;
            }
            let ok = layer_of(&target).is_some_and(|l| l > own);
            if !ok {
                out.push(format!(
                    "{}:{n}: {module} -> {target}: {}",
                    rel.display(),
                    line.trim()
                ));
            }
        }
    }
    out
}

fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        if p.is_dir() {
            rust_files(&p, out);
        } else if p.extension().is_some_and(|x| x == "rs") {
            out.push(p);
        }
    }
}

#[test]
fn no_module_imports_a_layer_above_its_own() {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let mut files = Vec::new();
    rust_files(&src, &mut files);
    files.sort();
    let mut bad = Vec::new();
    let mut modules = 0;
    for f in &files {
        let rel = f.strip_prefix(&src).unwrap();
        let Some(module) = module_of(rel) else {
            continue;
        };
        if test_only_file(rel) {
            continue;
        }
        modules += 1;
        bad.extend(violations(
            rel,
            &module,
            &std::fs::read_to_string(f).unwrap(),
        ));
    }
    assert!(
        modules > 80,
        "only {modules} files read under {}",
        src.display()
    );
    assert!(
        bad.is_empty(),
        "upward or sideways imports:\n{}",
        bad.join("\n")
    );
}

#[test]
fn every_module_of_the_library_has_a_layer() {
    let lib = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/src/lib.rs")).unwrap();
    let declared: Vec<&str> = lib
        .lines()
        .filter_map(|l| l.strip_prefix("pub mod "))
        .map(|l| l.trim_end_matches(';'))
        .collect();
    assert!(declared.len() > 10, "{declared:?}");
    for m in declared {
        assert!(layer_of(m).is_some(), "src/{m}: add it to LAYERS");
    }
}

#[test]
fn the_check_sees_upward_imports_in_every_form_and_ignores_tests_and_comments() {
    let rel = Path::new("view/status.rs");
    let up = "use crate::flight::Flight;\n";
    assert_eq!(violations(rel, "view", up).len(), 1);
    let grouped = "use crate::{\n    record::FrameRecord,\n    flight::{Flight, Step},\n};\n";
    let v = violations(rel, "view", grouped);
    assert_eq!(v.len(), 1, "{v:?}");
    assert!(v[0].contains("view -> flight"), "{v:?}");
    let path = "    let s = crate::flight::Step::Skipped;\n";
    assert_eq!(violations(rel, "view", path).len(), 1);
    assert_eq!(
        violations(rel, "view", "use crate::view::x;\n").len(),
        0,
        "itself"
    );
    let sideways = "use crate::view::Publisher;\n";
    assert_eq!(
        violations(Path::new("flight/mod.rs"), "flight", sideways).len(),
        1
    );
    let down = "use crate::record::FrameRecord;\nuse crate::vision::image::Image;\n";
    assert!(violations(rel, "view", down).is_empty());
    let tests = "fn f() {}\n#[cfg(test)]\nmod tests {\n    use crate::flight::Flight;\n}\nuse crate::vision::x;\n";
    assert!(violations(rel, "view", tests).is_empty());
    let comment = "//! See [`crate::flight`].\n/// As [`crate::sim`] does.\n";
    assert!(violations(rel, "view", comment).is_empty());
    assert_eq!(
        violations(rel, "nowhere", "").len(),
        1,
        "an unlisted module"
    );
}
