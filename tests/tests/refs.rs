//! The repository is self-contained (the checks of `tools/check-refs.sh`,
//! under `cargo test`):
//!
//! * no file refers to the developers' private notes outside the
//!   repository (a parent-directory `shared` tree, its spec or notes folders,
//!   or those documents by file name); the project's own documents are
//!   `docs/algorithm.md`, `docs/formats.md`, `docs/wire.md` and
//!   `docs/firmware.md`;
//! * every relative Markdown link resolves to an existing path;
//! * `docs/algorithm.md` keeps the section numbers the code cites (§N).
//!
//! Files: `git ls-files --cached --others --exclude-standard` when the
//! source is a git work tree, else every file outside `.git` and `target`
//! directories.

use std::path::{Path, PathBuf};
use std::process::Command;

/// The forbidden references, assembled so that this file does not contain
/// them itself.
const FORBIDDEN: [&str; 6] = [
    concat!("..", "/shared"),
    concat!("shared", "/spec"),
    concat!("shared", "/notes"),
    concat!("DGCC-AKF", ".md"),
    concat!("FORMATS", ".md"),
    concat!("toolchain", ".md"),
];

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("tests/ has a parent")
        .to_path_buf()
}

/// Repository-relative paths of the files to check.
fn files(root: &Path) -> Vec<PathBuf> {
    let git = Command::new("git")
        .args([
            "ls-files",
            "-z",
            "--cached",
            "--others",
            "--exclude-standard",
        ])
        .current_dir(root)
        .output();
    if let Ok(out) = git
        && out.status.success()
    {
        return out
            .stdout
            .split(|&b| b == 0)
            .filter(|p| !p.is_empty())
            .map(|p| PathBuf::from(String::from_utf8_lossy(p).into_owned()))
            .filter(|p| root.join(p).is_file())
            .collect();
    }
    let mut out = Vec::new();
    walk(root, Path::new(""), &mut out);
    out
}

fn walk(root: &Path, rel: &Path, out: &mut Vec<PathBuf>) {
    let Ok(entries) = std::fs::read_dir(root.join(rel)) else {
        return;
    };
    for e in entries.flatten() {
        let name = e.file_name();
        if name == ".git" || name == "target" {
            continue;
        }
        let rel = rel.join(&name);
        match e.file_type() {
            Ok(t) if t.is_dir() => walk(root, &rel, out),
            Ok(t) if t.is_file() => out.push(rel),
            _ => {}
        }
    }
}

/// The file's text, or `None` for a binary file (one holding a NUL byte).
fn text(path: &Path) -> Option<String> {
    let bytes = std::fs::read(path).ok()?;
    if bytes.contains(&0) {
        return None;
    }
    Some(String::from_utf8_lossy(&bytes).into_owned())
}

/// `(line, pattern)` of every forbidden reference in `text`.
fn forbidden_refs(text: &str) -> Vec<(usize, &'static str)> {
    let mut hits = Vec::new();
    for (i, line) in text.lines().enumerate() {
        for p in FORBIDDEN {
            if line.contains(p) {
                hits.push((i + 1, p));
            }
        }
    }
    hits
}

/// `(line, target)` of every link of a Markdown text: `[text](target)` and
/// `[label]: target`, outside fenced code blocks and inline code spans.
fn md_links(text: &str) -> Vec<(usize, String)> {
    let mut out = Vec::new();
    let mut fence = false;
    for (i, raw) in text.lines().enumerate() {
        let trimmed = raw.trim_start();
        if trimmed.starts_with("```") || trimmed.starts_with("~~~") {
            fence = !fence;
            continue;
        }
        if fence {
            continue;
        }
        // Drop inline code spans.
        let mut line = String::new();
        for (k, part) in raw.split('`').enumerate() {
            if k % 2 == 0 {
                line.push_str(part);
            }
        }
        let t = line.trim_start();
        if t.starts_with('[')
            && let Some(close) = t.find("]:")
            && !t[1..close].contains(']')
            && let Some(target) = t[close + 2..].split_whitespace().next()
        {
            out.push((i + 1, target.to_owned()));
        }
        let mut rest = line.as_str();
        while let Some(at) = rest.find("](") {
            let after = &rest[at + 2..];
            let end = after
                .find(|c: char| c == ')' || c.is_whitespace())
                .unwrap_or(after.len());
            if end > 0 {
                out.push((i + 1, after[..end].to_owned()));
            }
            rest = &after[end..];
        }
    }
    out
}

/// The path part of a link target that must exist, if it is a relative link.
fn local_path(target: &str) -> Option<&str> {
    let t = target.trim_start_matches('<').trim_end_matches('>');
    if t.starts_with("http://")
        || t.starts_with("https://")
        || t.starts_with("mailto:")
        || t.starts_with('#')
    {
        return None;
    }
    let path = t.split('#').next().unwrap_or("");
    (!path.is_empty()).then_some(path)
}

#[test]
fn no_file_refers_outside_the_repository() {
    let root = root();
    let files = files(&root);
    assert!(
        files.iter().any(|f| f == Path::new("README.md")),
        "the file list must include README.md (found {} files)",
        files.len()
    );
    let mut bad = Vec::new();
    for f in &files {
        let Some(text) = text(&root.join(f)) else {
            continue;
        };
        for (line, p) in forbidden_refs(&text) {
            bad.push(format!("{}:{line}: {p}", f.display()));
        }
    }
    assert!(
        bad.is_empty(),
        "these lines point outside the repository (use docs/*.md):\n{}",
        bad.join("\n")
    );
}

#[test]
fn relative_markdown_links_resolve() {
    let root = root();
    let mut checked = 0;
    let mut bad = Vec::new();
    for f in files(&root) {
        if f.extension().is_none_or(|e| e != "md") {
            continue;
        }
        let Some(text) = text(&root.join(&f)) else {
            continue;
        };
        let dir = f.parent().unwrap_or(Path::new(""));
        for (line, target) in md_links(&text) {
            let Some(path) = local_path(&target) else {
                continue;
            };
            checked += 1;
            let resolved = match path.strip_prefix('/') {
                Some(abs) => root.join(abs),
                None => root.join(dir).join(path),
            };
            if !resolved.exists() {
                bad.push(format!("{}:{line}: {target}", f.display()));
            }
        }
    }
    assert!(checked > 0, "no relative Markdown link was found at all");
    assert!(bad.is_empty(), "broken Markdown links:\n{}", bad.join("\n"));
}

#[test]
fn algorithm_md_keeps_the_cited_section_numbers() {
    let text =
        std::fs::read_to_string(root().join("docs/algorithm.md")).expect("docs/algorithm.md");
    let headings: Vec<&str> = text.lines().filter(|l| l.starts_with('#')).collect();
    for section in [
        "§1 ", "§2 ", "§3 ", "§4 ", "§5 ", "§5.1 ", "§6 ", "§6a ", "§7 ", "§8 ", "§9 ", "§10 ",
        "§11 ", "§11.1 ",
    ] {
        assert!(
            headings.iter().any(|h| h.contains(section)),
            "docs/algorithm.md has no heading for {section}"
        );
    }
    for appendix in ["Appendix A.", "Appendix B."] {
        assert!(
            headings.iter().any(|h| h.contains(appendix)),
            "docs/algorithm.md has no heading for {appendix}"
        );
    }
}

#[test]
fn the_tree_walk_skips_git_and_target() {
    // The fallback file list (a source tree without git).
    let root = root();
    let mut out = Vec::new();
    walk(&root, Path::new(""), &mut out);
    for f in ["README.md", "docs/algorithm.md", "tools/check-refs.sh"] {
        assert!(out.iter().any(|p| p == Path::new(f)), "{f} not found");
    }
    assert!(
        !out.iter().any(|p| p
            .components()
            .any(|c| c.as_os_str() == ".git" || c.as_os_str() == "target")),
        "the walk entered .git or target"
    );
}

#[test]
fn the_checks_can_fail() {
    // The detectors find what they are meant to find (so a passing check
    // means something).
    let sample = format!("ok\nsee {}/x\n", FORBIDDEN[0]);
    assert_eq!(forbidden_refs(&sample), vec![(2, FORBIDDEN[0])]);
    assert_eq!(
        forbidden_refs(&format!("the {} table", FORBIDDEN[4])),
        vec![(1, FORBIDDEN[4])]
    );
    assert!(forbidden_refs("docs/formats.md and docs/algorithm.md").is_empty());

    let md = "[a](x.md) and [b](<y.md>) `[c](code.md)`\n```\n[d](fenced.md)\n```\n[e]: ref.md\n[f](https://e.org) [g](#anchor) [h](dir/file.md#part)\n";
    let links: Vec<String> = md_links(md).into_iter().map(|(_, t)| t).collect();
    assert_eq!(
        links,
        [
            "x.md",
            "<y.md>",
            "ref.md",
            "https://e.org",
            "#anchor",
            "dir/file.md#part"
        ]
    );
    let local: Vec<&str> = links.iter().filter_map(|t| local_path(t)).collect();
    assert_eq!(local, ["x.md", "y.md", "ref.md", "dir/file.md"]);
}
