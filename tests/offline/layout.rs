//! The source tree keeps its layers: each top-level module uses only the layers before it
//! (no import cycles; the binary, `src/main.rs` and `src/cli/`, above them all), each
//! configuration section is declared by the layer that reads it in a leaf `config.rs` that
//! only `src/config/` gathers, `unsafe`
//! lives only in `src/mujoco/` and `src/os.rs`, and no hand-written function runs past about
//! 100 lines.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// Top-level modules by layer: a module may use modules of a lower rank only.
const LAYERS: &[(&str, u8)] = &[
    ("mujoco", 0),
    ("os", 0),
    ("plan", 0),
    ("rng", 0),
    ("config", 1),
    ("cell", 2),
    ("sim", 3),
    ("task", 4),
    ("mpc", 5),
    ("agent", 6),
    ("eval", 7),
    ("service", 8),
];

/// The binary's modules: `src/main.rs` and its `src/cli/` folder (declared by main.rs, not by
/// lib.rs). The command line sits above every layer: it may use any of them.
const BINARY: &[&str] = &["main", "cli"];

fn sources(dir: &Path, out: &mut Vec<PathBuf>) {
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        if p.is_dir() {
            sources(&p, out);
        } else if p.extension().is_some_and(|x| x == "rs") {
            out.push(p);
        }
    }
}

/// The file's code with comments and string literals' contents removed (line by line,
/// enough for this tree: no block comments).
fn code_lines(text: &str) -> Vec<String> {
    text.lines()
        .map(|l| {
            let mut out = String::new();
            let mut in_str = false;
            let mut prev = ' ';
            let mut chars = l.chars().peekable();
            while let Some(c) = chars.next() {
                if !in_str && c == '/' && chars.peek() == Some(&'/') {
                    break;
                }
                if c == '"' && prev != '\\' {
                    in_str = !in_str;
                    out.push(c);
                } else if !in_str {
                    out.push(c);
                }
                prev = c;
            }
            out
        })
        .collect()
}

fn top_module(p: &Path) -> String {
    let rel = p.strip_prefix("src").unwrap();
    let first = rel
        .components()
        .next()
        .unwrap()
        .as_os_str()
        .to_string_lossy();
    first.trim_end_matches(".rs").to_string()
}

fn all() -> Vec<(PathBuf, String)> {
    let mut files = Vec::new();
    sources(Path::new("src"), &mut files);
    files.sort();
    files
        .into_iter()
        .map(|p| {
            let t = std::fs::read_to_string(&p).unwrap();
            (p, t)
        })
        .collect()
}

#[test]
fn every_module_uses_only_the_layers_before_it() {
    let rank: BTreeMap<&str, u8> = LAYERS.iter().cloned().collect();
    let mut bad = Vec::new();
    for (p, text) in all() {
        let top = top_module(&p);
        let Some(&own) = rank.get(top.as_str()) else {
            assert!(
                top == "lib" || BINARY.contains(&top.as_str()),
                "{}: a module outside the layers",
                p.display()
            );
            continue;
        };
        for (n, line) in code_lines(&text).iter().enumerate() {
            for (i, _) in line.match_indices("crate::") {
                let used: String = line[i + 7..]
                    .chars()
                    .take_while(|c| c.is_ascii_alphanumeric() || *c == '_')
                    .collect();
                // The loader gathers the sections the layers declare in their leaf
                // `config.rs` files (`crate::mpc::config::PlannerConfig`, ...).
                if top == "config" && section_path(&line[i + 7..]) {
                    continue;
                }
                if let Some(&r) = rank.get(used.as_str()) {
                    if r > own || (r == own && used != top) {
                        bad.push(format!("{}:{}: {top} uses {used}", p.display(), n + 1));
                    }
                }
            }
        }
    }
    assert!(bad.is_empty(), "layer violations:\n{}", bad.join("\n"));
}

/// Whether a path after `crate::` names a layer's configuration module: its last module
/// segment is `config` (`mpc::config::PlannerConfig`, `task::singulation::config::{..}`).
fn section_path(path: &str) -> bool {
    let path: String = path
        .chars()
        .take_while(|c| c.is_ascii_alphanumeric() || *c == '_' || *c == ':')
        .collect();
    let segs: Vec<&str> = path.split("::").filter(|s| !s.is_empty()).collect();
    segs.len() >= 2 && segs[1..].contains(&"config") && segs[0] != "config"
}

/// A layer's own section (`src/<layer>/**/config.rs`) is a leaf: it names only the loader's
/// shared checks (`crate::config`), the plan's types and other layers' sections, so the
/// loader can gather every section without pulling a layer's code under itself.
#[test]
fn each_section_is_declared_by_its_layer_in_a_leaf_file() {
    assert!(section_path("mpc::config::PlannerConfig;"));
    assert!(section_path("task::singulation::config::{MarginFrom, X};"));
    assert!(!section_path("mpc::pool::RolloutPool;") && !section_path("config::Config;"));
    let mut sections = Vec::new();
    let mut bad = Vec::new();
    for (p, text) in all() {
        if top_module(&p) == "config" || !p.ends_with("config.rs") {
            continue;
        }
        sections.push(p.display().to_string());
        for (n, line) in code_lines(&text).iter().enumerate() {
            for (i, _) in line.match_indices("crate::") {
                let rest = &line[i + 7..];
                let leaf = rest.starts_with("config::")
                    || rest.starts_with("plan::")
                    || section_path(rest);
                if !leaf {
                    bad.push(format!("{}:{}: {}", p.display(), n + 1, line.trim()));
                }
            }
        }
    }
    for owner in [
        "src/cell/config.rs",
        "src/sim/config.rs",
        "src/task/singulation/config.rs",
        "src/mpc/config.rs",
        "src/agent/config.rs",
        "src/service/config.rs",
    ] {
        assert!(sections.iter().any(|s| s == owner), "{owner} missing");
    }
    let loader = std::fs::read_to_string("src/config/mod.rs").unwrap();
    assert!(
        !code_lines(&loader)
            .iter()
            .any(|l| l.contains("pub struct") && !l.contains("pub struct Config ")),
        "src/config/mod.rs declares a section itself"
    );
    assert!(
        bad.is_empty(),
        "sections that are not leaves:\n{}",
        bad.join("\n")
    );
}

#[test]
fn the_binary_modules_stay_out_of_the_library() {
    let lib = std::fs::read_to_string("src/lib.rs").unwrap();
    for line in code_lines(&lib) {
        let words: Vec<&str> = line
            .split(|c: char| !c.is_alphanumeric() && c != '_')
            .filter(|w| !w.is_empty())
            .collect();
        for w in words.windows(2) {
            assert!(
                !(w[0] == "mod" && BINARY.contains(&w[1])),
                "src/lib.rs declares the binary's module {}",
                w[1]
            );
        }
    }
}

#[test]
fn unsafe_code_lives_only_in_the_ffi_and_os_modules() {
    let mut bad = Vec::new();
    for (p, text) in all() {
        let top = top_module(&p);
        if top == "mujoco" || top == "os" {
            continue;
        }
        // Comments too: outside those modules the word has no business at all.
        for (n, line) in text.lines().enumerate() {
            if line
                .split(|c: char| !c.is_alphanumeric() && c != '_')
                .any(|w| w == "unsafe")
            {
                bad.push(format!("{}:{}", p.display(), n + 1));
            }
        }
    }
    assert!(
        bad.is_empty(),
        "unsafe outside src/mujoco and src/os.rs: {bad:?}"
    );
}

#[test]
fn no_hand_written_function_is_longer_than_about_100_lines() {
    let mut long = Vec::new();
    let files = all();
    assert!(
        files.iter().any(|(p, _)| p.starts_with("src/cli")),
        "the scan misses the binary's src/cli/"
    );
    for (p, text) in files {
        if p.ends_with("bindings.rs") {
            continue; // generated by bindgen
        }
        let lines = code_lines(&text);
        let mut i = 0;
        while i < lines.len() {
            let l = lines[i].trim_start();
            let is_fn = [
                "fn ",
                "pub fn ",
                "pub(crate) fn ",
                "async fn ",
                "pub async fn ",
            ]
            .iter()
            .any(|k| l.starts_with(k));
            if is_fn && !l.trim_end().ends_with(';') {
                let (mut depth, mut seen, mut j) = (0i32, false, i);
                while j < lines.len() {
                    depth += lines[j].matches('{').count() as i32;
                    depth -= lines[j].matches('}').count() as i32;
                    seen |= lines[j].contains('{');
                    if seen && depth <= 0 {
                        break;
                    }
                    j += 1;
                }
                if j - i + 1 > 105 {
                    long.push(format!("{}:{} ({} lines)", p.display(), i + 1, j - i + 1));
                }
            }
            i += 1;
        }
    }
    assert!(
        long.is_empty(),
        "functions longer than ~100 lines: {long:?}"
    );
}

#[test]
fn the_service_drives_the_agent_and_never_the_evaluation_code() {
    let mut bad = Vec::new();
    for (p, text) in all() {
        if top_module(&p) != "service" {
            continue;
        }
        for (n, line) in code_lines(&text).iter().enumerate() {
            if line.contains("crate::eval") {
                bad.push(format!("{}:{}", p.display(), n + 1));
            }
        }
    }
    assert!(bad.is_empty(), "src/service/ uses crate::eval: {bad:?}");
}

/// Code lines of a file: neither blank nor comment, outside its `#[cfg(test)]` module.
fn code_line_count(text: &str) -> usize {
    let lines = code_lines(text);
    let end = lines
        .iter()
        .position(|l| l.trim() == "#[cfg(test)]")
        .unwrap_or(lines.len());
    lines[..end].iter().filter(|l| !l.trim().is_empty()).count()
}

#[test]
fn no_hand_written_file_is_longer_than_600_code_lines() {
    let mut long = Vec::new();
    for (p, text) in all() {
        if p.ends_with("bindings.rs") {
            continue; // generated by bindgen
        }
        let n = code_line_count(&text);
        if n > 600 {
            long.push(format!("{} ({n} code lines)", p.display()));
        }
    }
    assert!(long.is_empty(), "files over 600 code lines: {long:?}");
}

#[test]
fn the_code_line_count_skips_comments_blanks_and_tests() {
    let text =
        "//! doc\nfn a() {}\n\n// note\nfn b() {}\n#[cfg(test)]\nmod tests {\n    fn c() {}\n}\n";
    assert_eq!(code_line_count(text), 2);
}

/// The singulation's words, which the generic planner (`src/mpc/`) must not name in code:
/// the task hands it numbers instead (`crate::task::SamplingShape`, `Bounds`,
/// `RolloutModel`), as MuJoCo MPC's planners know nothing of any task.
const TASK_WORDS: &[&str] = &[
    "box", "pad", "pallet", "carry", "hold", "stall", "focus", "scene", "phase",
];

/// Identifiers allowed despite a task word in them: `hold_plan` is a plan that holds a
/// constant value (the start of every planner), not the task's hold at the goal.
const TASK_WORDS_ALLOWED: &[&str] = &["hold_plan"];

/// The lowercase parts of an identifier: split at `_` and at CamelCase humps
/// (`SamplingShape` → sampling, shape; `HTTPServer` → http, server).
fn identifier_parts(ident: &str) -> Vec<String> {
    let mut parts = Vec::new();
    for piece in ident.split('_').filter(|p| !p.is_empty()) {
        let cs: Vec<char> = piece.chars().collect();
        let mut cur = String::new();
        for (i, &c) in cs.iter().enumerate() {
            let hump = c.is_uppercase()
                && i > 0
                && (cs[i - 1].is_lowercase()
                    || cs[i - 1].is_ascii_digit()
                    || cs.get(i + 1).is_some_and(|n| n.is_lowercase()));
            if hump && !cur.is_empty() {
                parts.push(std::mem::take(&mut cur));
            }
            cur.extend(c.to_lowercase());
        }
        if !cur.is_empty() {
            parts.push(cur);
        }
    }
    parts
}

/// Whether `part` is `word` or one of its inflections (plural, -ing, -ed).
fn is_form_of(part: &str, word: &str) -> bool {
    let stem = word.strip_suffix('y').map(|s| format!("{s}i"));
    let mut forms = vec![
        word.to_string(),
        format!("{word}s"),
        format!("{word}es"),
        format!("{word}ing"),
        format!("{word}ed"),
    ];
    if let Some(s) = stem {
        forms.extend([format!("{s}es"), format!("{s}ed")]);
    }
    forms.iter().any(|f| f == part)
}

#[test]
fn the_planners_name_no_task_words_in_code() {
    assert_eq!(identifier_parts("SamplingShape"), ["sampling", "shape"]);
    assert_eq!(
        identifier_parts("couple_carry_rot"),
        ["couple", "carry", "rot"]
    );
    assert_eq!(identifier_parts("HTTPServer2x"), ["http", "server2x"]);
    assert!(is_form_of("pads", "pad") && is_form_of("carried", "carry"));
    assert!(is_form_of("carrying", "carry") && !is_form_of("padding", "pad"));
    let mut bad = Vec::new();
    for (p, text) in all() {
        if top_module(&p) != "mpc" {
            continue;
        }
        for (n, line) in code_lines(&text).iter().enumerate() {
            let idents = line
                .split(|c: char| !c.is_alphanumeric() && c != '_')
                .filter(|w| w.chars().next().is_some_and(|c| !c.is_ascii_digit()))
                .filter(|w| !TASK_WORDS_ALLOWED.contains(w));
            for ident in idents {
                let parts = identifier_parts(ident);
                if let Some(w) = TASK_WORDS
                    .iter()
                    .find(|w| parts.iter().any(|part| is_form_of(part, w)))
                {
                    bad.push(format!("{}:{}: `{ident}` ({w})", p.display(), n + 1));
                }
            }
        }
    }
    assert!(
        bad.is_empty(),
        "task words in the generic planner's code:\n{}",
        bad.join("\n")
    );
}
