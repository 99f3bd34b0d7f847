//! Every relative link in the repository's Markdown files resolves in a clean checkout.
//!
//! The files looked at are those a clean clone would have: `git ls-files --cached --others
//! --exclude-standard` (tracked files and new files that are not ignored), or, without git, every
//! file under the repository except `target/` and `.git/`. In each `*.md` file, outside fenced
//! code blocks and code spans, every inline link or image `[text](path)`, `[text](path#anchor)`
//! and every reference definition `[label]: path` is checked:
//! - links with a scheme (`http:`, `https:`, `mailto:` …) are left alone;
//! - the path, relative to the linking file (or to the repository root when it starts with
//!   `/`), must stay inside the repository and name a file or a directory of the checkout;
//! - an anchor on a Markdown target (or a bare `#anchor`) must name one of its headings, by
//!   GitHub's rule (lower case, punctuation removed, spaces to hyphens, `-1`, `-2` … for
//!   repeats), or an HTML `id`/`name` in it.
//!
//! A second check keeps the code's citations of the model true: every mention of `MODEL.md` in
//! the checkout's sources, scripts and Markdown must be `docs/MODEL.md`, and every section it
//! cites (`docs/MODEL.md §7`, `§7–§11`, `section 11`) must be a heading of that file.
//!
//! A small parser with the standard library is enough for the Markdown this project writes;
//! its rules are tested below on a sample.

use std::collections::{BTreeSet, HashMap};
use std::path::{Component, Path, PathBuf};
use std::process::Command;

/// A link found in a Markdown file: 1-based line and the destination as written.
#[derive(Debug, Clone, PartialEq)]
struct Link {
    line: usize,
    destination: String,
}

/// The text with every fenced code block's lines blanked (newlines kept, so positions keep
/// their line numbers).
fn without_fenced_code(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    let mut fence: Option<(char, usize)> = None;
    for line in text.split_inclusive('\n') {
        let trimmed = line.trim_start_matches(' ');
        let indent = line.len() - trimmed.len();
        let run = |c: char| trimmed.chars().take_while(|&x| x == c).count();
        let opener = if indent <= 3 {
            ['`', '~'].into_iter().map(|c| (c, run(c))).find(|&(_, n)| n >= 3)
        } else {
            None
        };
        match (fence, opener) {
            (None, Some(f)) => {
                fence = Some(f);
                out.push('\n');
            }
            (Some((c, n)), Some((c2, n2))) if c == c2 && n2 >= n && trimmed[n2..].trim().is_empty() => {
                fence = None;
                out.push('\n');
            }
            (Some(_), _) => out.push_str(if line.ends_with('\n') { "\n" } else { "" }),
            (None, None) => out.push_str(line),
        }
    }
    out
}

/// Length of the backtick run starting at byte `i`.
fn backtick_run(b: &[u8], i: usize) -> usize {
    b[i..].iter().take_while(|&&c| c == b'`').count()
}

/// End (exclusive) of the code span opened by the backtick run at `i`, if it closes.
fn code_span_end(b: &[u8], i: usize) -> Option<usize> {
    let n = backtick_run(b, i);
    let mut j = i + n;
    while j < b.len() {
        if b[j] == b'`' {
            let m = backtick_run(b, j);
            if m == n {
                return Some(j + m);
            }
            j += m;
        } else {
            j += 1;
        }
    }
    None
}

/// Whether a blank line follows the newline at byte `i` (only spaces or tabs before the next newline).
fn paragraph_break(b: &[u8], i: usize) -> bool {
    let rest = &b[i + 1..];
    let blanks = rest.iter().take_while(|&&c| c == b' ' || c == b'\t').count();
    rest.get(blanks) == Some(&b'\n')
}

/// Index of the `]` closing the `[` at `open`, within the paragraph, skipping code spans.
fn closing_bracket(b: &[u8], open: usize) -> Option<usize> {
    let mut depth = 0usize;
    let mut j = open;
    while j < b.len() {
        match b[j] {
            b'\\' => j += 1,
            b'`' => {
                if let Some(end) = code_span_end(b, j) {
                    j = end;
                    continue;
                }
            }
            b'[' => depth += 1,
            b']' => {
                depth -= 1;
                if depth == 0 {
                    return Some(j);
                }
            }
            b'\n' if paragraph_break(b, j) => return None,
            _ => {}
        }
        j += 1;
    }
    None
}

/// The destination of the inline link whose `(` is at `open`, and the index after its `)`.
fn inline_destination(text: &str, open: usize) -> Option<(String, usize)> {
    let b = text.as_bytes();
    let mut j = open + 1;
    while j < b.len() && (b[j] == b' ' || b[j] == b'\n') {
        j += 1;
    }
    let start = j;
    let destination;
    if j < b.len() && b[j] == b'<' {
        let end = text[j..].find('>')? + j;
        destination = text[j + 1..end].to_string();
        j = end + 1;
    } else {
        let mut depth = 0usize;
        while j < b.len() && !b[j].is_ascii_whitespace() {
            match b[j] {
                b'\\' => j += 1,
                b'(' => depth += 1,
                b')' if depth == 0 => break,
                b')' => depth -= 1,
                _ => {}
            }
            j += 1;
        }
        destination = text[start..j.min(b.len())].to_string();
    }
    // a title may follow; the link ends at the next `)`
    let close = text[j.min(b.len())..].find(')')? + j;
    Some((destination, close + 1))
}

/// Every link of a Markdown text (inline links and images, reference definitions), outside
/// code. Bare `#anchor` links are included.
fn links(markdown: &str) -> Vec<Link> {
    let text = without_fenced_code(markdown);
    let b = text.as_bytes();
    let line_of = |pos: usize| text[..pos].matches('\n').count() + 1;
    let mut found = Vec::new();
    // reference definitions: `[label]: destination` at the start of a line
    let mut offset = 0;
    for line in text.split_inclusive('\n') {
        let t = line.trim_start_matches(' ');
        if line.len() - t.len() <= 3 && t.starts_with('[') {
            if let Some(close) = t.find("]:") {
                if !t[1..close].contains(']') {
                    if let Some(dest) = t[close + 2..].split_whitespace().next() {
                        let dest = dest.trim_start_matches('<').trim_end_matches('>');
                        found.push(Link { line: line_of(offset), destination: dest.to_string() });
                    }
                }
            }
        }
        offset += line.len();
    }
    // inline links
    let mut i = 0;
    while i < b.len() {
        match b[i] {
            b'\\' => i += 2,
            b'`' => match code_span_end(b, i) {
                Some(end) => i = end,
                None => i += backtick_run(b, i),
            },
            b'[' => match closing_bracket(b, i) {
                Some(close) if close + 1 < b.len() && b[close + 1] == b'(' => match inline_destination(&text, close + 1) {
                    Some((destination, after)) => {
                        found.push(Link { line: line_of(i), destination });
                        i = after;
                    }
                    None => i += 1,
                },
                _ => i += 1,
            },
            _ => i += 1,
        }
    }
    found.sort_by_key(|l| l.line);
    found
}

/// GitHub's anchor of a heading's text: links reduced to their text, code marks dropped,
/// lower case, everything but letters, digits, `-`, `_` and spaces removed, spaces to `-`.
fn slug(heading: &str) -> String {
    let mut plain = String::new();
    let mut rest = heading;
    // [text](url) → text
    while let Some(open) = rest.find('[') {
        plain.push_str(&rest[..open]);
        let after = &rest[open + 1..];
        match after.find("](").and_then(|c| after[c..].find(')').map(|e| (c, c + e))) {
            Some((c, e)) => {
                plain.push_str(&after[..c]);
                rest = &after[e + 1..];
            }
            None => {
                plain.push('[');
                rest = after;
            }
        }
    }
    plain.push_str(rest);
    plain
        .to_lowercase()
        .chars()
        .filter(|&c| c.is_alphanumeric() || c == '-' || c == '_' || c == ' ')
        .map(|c| if c == ' ' { '-' } else { c })
        .collect()
}

/// Every anchor a Markdown text defines: its headings' slugs (repeats numbered) and HTML
/// `id="…"` / `name="…"` attributes.
fn anchors(markdown: &str) -> BTreeSet<String> {
    let text = without_fenced_code(markdown);
    let mut seen: HashMap<String, usize> = HashMap::new();
    let mut out = BTreeSet::new();
    for line in text.lines() {
        let t = line.trim_start_matches(' ');
        let hashes = t.chars().take_while(|&c| c == '#').count();
        if line.len() - t.len() <= 3 && (1..=6).contains(&hashes) && t[hashes..].chars().next().map_or(true, |c| c == ' ' || c == '\t') {
            let title = t[hashes..].trim().trim_end_matches('#').trim();
            let base = slug(title);
            let n = seen.entry(base.clone()).or_insert(0);
            out.insert(if *n == 0 { base.clone() } else { format!("{base}-{n}") });
            *n += 1;
        }
        for attr in ["id=\"", "name=\""] {
            let mut rest = line;
            while let Some(p) = rest.find(attr) {
                let value = &rest[p + attr.len()..];
                if let Some(end) = value.find('"') {
                    out.insert(value[..end].to_string());
                }
                rest = value;
            }
        }
    }
    out
}

/// `%XX` escapes decoded (a destination with spaces is written `%20`).
fn percent_decode(s: &str) -> String {
    let b = s.as_bytes();
    let hex = |c: u8| (c as char).to_digit(16).map(|d| d as u8);
    let mut out = Vec::with_capacity(b.len());
    let mut i = 0;
    while i < b.len() {
        if b[i] == b'%' && i + 2 < b.len() {
            if let (Some(h), Some(l)) = (hex(b[i + 1]), hex(b[i + 2])) {
                out.push(16 * h + l);
                i += 3;
                continue;
            }
        }
        out.push(b[i]);
        i += 1;
    }
    String::from_utf8_lossy(&out).into_owned()
}

/// Whether a destination names something outside the repository by a scheme (`https:`, `mailto:` …).
fn has_scheme(destination: &str) -> bool {
    match destination.find(':') {
        Some(p) => {
            let scheme = &destination[..p];
            !scheme.is_empty()
                && scheme.chars().next().is_some_and(|c| c.is_ascii_alphabetic())
                && scheme.chars().all(|c| c.is_ascii_alphanumeric() || c == '+' || c == '-' || c == '.')
        }
        None => false,
    }
}

/// `path` joined onto `base` (both relative to the repository root) with `.` and `..` resolved;
/// None when it climbs out of the repository.
fn normalise(base: &Path, path: &str) -> Option<PathBuf> {
    let joined = if path.starts_with('/') { PathBuf::from(path.trim_start_matches('/')) } else { base.join(path) };
    let mut parts: Vec<&std::ffi::OsStr> = Vec::new();
    for c in joined.components() {
        match c {
            Component::Normal(p) => parts.push(p),
            Component::ParentDir => {
                parts.pop()?;
            }
            Component::CurDir => {}
            Component::RootDir | Component::Prefix(_) => return None,
        }
    }
    Some(parts.iter().collect())
}

/// The files of a clean checkout, relative to the root.
fn checkout_files(root: &Path) -> Vec<PathBuf> {
    let git = Command::new("git")
        .args(["ls-files", "-z", "--cached", "--others", "--exclude-standard"])
        .current_dir(root)
        .output();
    if let Ok(out) = git {
        if out.status.success() {
            return out
                .stdout
                .split(|&c| c == 0)
                .filter(|p| !p.is_empty())
                .map(|p| PathBuf::from(String::from_utf8_lossy(p).into_owned()))
                // deleted in the working tree but still in the index: not in the checkout to come
                .filter(|p| root.join(p).is_file())
                .collect();
        }
    }
    let mut files = Vec::new();
    let mut stack = vec![PathBuf::new()];
    while let Some(dir) = stack.pop() {
        let Ok(entries) = std::fs::read_dir(root.join(&dir)) else { continue };
        for e in entries.flatten() {
            let rel = dir.join(e.file_name());
            let Ok(kind) = e.file_type() else { continue };
            if kind.is_dir() {
                if e.file_name() != "target" && e.file_name() != ".git" {
                    stack.push(rel);
                }
            } else {
                files.push(rel);
            }
        }
    }
    files
}

/// Problems of one file's links: "file:line: `destination`: what is wrong".
fn check_file(root: &Path, file: &Path, files: &BTreeSet<PathBuf>, dirs: &BTreeSet<PathBuf>) -> (usize, Vec<String>) {
    let text = std::fs::read_to_string(root.join(file)).unwrap_or_else(|e| panic!("{}: cannot read: {e}", file.display()));
    let base = file.parent().unwrap_or(Path::new(""));
    let mut problems = Vec::new();
    let mut checked = 0;
    for link in links(&text) {
        let dest = link.destination.trim();
        if dest.is_empty() || has_scheme(dest) {
            continue;
        }
        checked += 1;
        let mut report = |why: String| problems.push(format!("{}:{}: `{}`: {why}", file.display(), link.line, link.destination));
        let (path_part, anchor) = match dest.split_once('#') {
            Some((p, a)) => (p, Some(a)),
            None => (dest, None),
        };
        let path_part = path_part.split('?').next().unwrap_or("");
        let target = if path_part.is_empty() {
            file.to_path_buf()
        } else {
            match normalise(base, &percent_decode(path_part)) {
                Some(t) => t,
                None => {
                    report("points outside the repository".into());
                    continue;
                }
            }
        };
        let is_file = files.contains(&target);
        if !is_file && !dirs.contains(&target) && target != Path::new("") {
            report(format!("{} is not in the checkout", target.display()));
            continue;
        }
        if let Some(anchor) = anchor {
            if is_file && target.extension().is_some_and(|e| e == "md") {
                let target_text = std::fs::read_to_string(root.join(&target)).unwrap_or_default();
                let wanted = percent_decode(anchor).to_lowercase();
                if !anchors(&target_text).contains(&wanted) {
                    report(format!("{} has no heading or id with anchor #{wanted}", target.display()));
                }
            }
        }
    }
    (checked, problems)
}

#[test]
fn every_relative_markdown_link_resolves() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let list = checkout_files(root);
    let files: BTreeSet<PathBuf> = list.iter().cloned().collect();
    let dirs: BTreeSet<PathBuf> = list.iter().flat_map(|f| f.ancestors().skip(1).map(Path::to_path_buf)).collect();
    let markdown: Vec<&PathBuf> = list.iter().filter(|f| f.extension().is_some_and(|e| e == "md")).collect();
    assert!(markdown.iter().any(|f| f.as_path() == Path::new("README.md")), "README.md not found among {} files", list.len());
    let mut problems = Vec::new();
    let mut checked = 0;
    for f in &markdown {
        let (n, p) = check_file(root, f, &files, &dirs);
        checked += n;
        problems.extend(p);
    }
    // The README links at least ARCHITECTURE.md and docs/MODEL.md: a check that found no link
    // would be checking nothing.
    assert!(checked >= 2, "only {checked} relative links found in {} Markdown files", markdown.len());
    assert!(problems.is_empty(), "{} dangling Markdown links:\n{}", problems.len(), problems.join("\n"));
}

#[test]
fn parser_finds_links_outside_code_and_reads_headings_as_github_does() {
    let sample = "\
# Title: the *model* (§1)
See [`MODEL.md`](docs/MODEL.md) and ![fig](a/b.png \"title\"), [x](<with space.md#top>).
Not `[code](span.md)`, not \\[escaped](e.md); [multi
line](m.md); [a [nested] text](n.md) and [x](f(1).md).
```text
[fenced](fence.md)
```
~~~~
[tilde](tilde.md)
~~~~
[ref]: ref/target.md \"t\"
## Title: the model (§1)
## §8.1 The `stability` cone
<a id=\"custom\"></a>
[same](#title-the-model-1) [web](https://example.org) [mail](mailto:a@b.c)
";
    let got: Vec<(usize, String)> = links(sample).into_iter().map(|l| (l.line, l.destination)).collect();
    let want: Vec<(usize, String)> = vec![
        (2, "docs/MODEL.md".into()),
        (2, "a/b.png".into()),
        (2, "with space.md#top".into()),
        (3, "m.md".into()),
        (4, "n.md".into()),
        (4, "f(1).md".into()),
        (11, "ref/target.md".into()),
        (15, "#title-the-model-1".into()),
        (15, "https://example.org".into()),
        (15, "mailto:a@b.c".into()),
    ];
    assert_eq!(got, want);
    let a = anchors(sample);
    for expected in ["title-the-model-1", "title-the-model-1-1", "81-the-stability-cone", "custom"] {
        assert!(a.contains(expected), "anchor {expected} missing from {a:?}");
    }
    assert!(has_scheme("https://x") && has_scheme("mailto:a") && !has_scheme("docs/MODEL.md"));
    assert_eq!(normalise(Path::new("validation/hertz"), "../../docs/MODEL.md"), Some(PathBuf::from("docs/MODEL.md")));
    assert_eq!(normalise(Path::new(""), "../shared/design/MODEL.md"), None);
    assert_eq!(percent_decode("with%20space.md"), "with space.md");
}

/// The section numbers `§n` (and `§n.m`) that docs/MODEL.md's headings define.
fn model_sections(model: &str) -> BTreeSet<String> {
    without_fenced_code(model)
        .lines()
        .filter_map(|l| l.trim_start_matches('#').strip_prefix(' ').filter(|_| l.starts_with('#')))
        .filter_map(|title| title.strip_prefix('§'))
        .map(|rest| rest.chars().take_while(|c| c.is_ascii_digit() || *c == '.').collect::<String>())
        .map(|n| n.trim_end_matches('.').to_string())
        .filter(|n| !n.is_empty())
        .collect()
}

/// The section numbers cited right after a mention of the model document: `… §7`, `… §7–§11`,
/// `… section 11`; empty when it cites the document as a whole.
fn cited_sections(after: &str) -> Vec<String> {
    let number = |s: &str| s.chars().take_while(|c| c.is_ascii_digit() || *c == '.').collect::<String>().trim_end_matches('.').to_string();
    let mut out = Vec::new();
    if let Some(rest) = after.strip_prefix(" §") {
        let first = number(rest);
        let rest = &rest[first.len()..];
        out.push(first);
        if let Some(second) = rest.strip_prefix("–§").or_else(|| rest.strip_prefix("-§")) {
            out.push(number(second));
        }
    } else if let Some(rest) = after.strip_prefix(" section ") {
        out.push(number(rest));
    }
    out.retain(|n| !n.is_empty());
    out
}

#[test]
fn every_citation_of_the_model_names_docs_model_md_and_an_existing_section() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let model = std::fs::read_to_string(root.join("docs/MODEL.md")).expect("docs/MODEL.md exists");
    let sections = model_sections(&model);
    assert!(sections.contains("1") && sections.contains("13"), "sections read from docs/MODEL.md: {sections:?}");
    let own = [Path::new("docs/MODEL.md"), Path::new("tests/markdown_links.rs")];
    let mut problems = Vec::new();
    let mut citations = 0;
    for file in checkout_files(root) {
        let text_like = file.extension().is_some_and(|e| ["rs", "py", "md", "geo", "toml", "sh"].iter().any(|x| e == *x));
        if !text_like || own.contains(&file.as_path()) {
            continue;
        }
        let Ok(text) = std::fs::read_to_string(root.join(&file)) else { continue };
        for (n, line) in text.lines().enumerate() {
            let mut from = 0;
            while let Some(p) = line[from..].find("MODEL.md") {
                let at = from + p;
                from = at + "MODEL.md".len();
                citations += 1;
                if !line[..at].ends_with("docs/") {
                    problems.push(format!("{}:{}: cites MODEL.md without `docs/`: {}", file.display(), n + 1, line.trim()));
                    continue;
                }
                for s in cited_sections(&line[from..]) {
                    if !sections.contains(&s) {
                        problems.push(format!("{}:{}: docs/MODEL.md has no §{s}: {}", file.display(), n + 1, line.trim()));
                    }
                }
            }
        }
    }
    // The README, the code and the validation scripts cite the model in more than a dozen places.
    assert!(citations >= 10, "only {citations} citations of the model found");
    assert!(problems.is_empty(), "{} citations of the model to fix:\n{}", problems.len(), problems.join("\n"));
}

#[test]
fn section_citations_are_read_in_each_written_form() {
    assert_eq!(cited_sections(" §7–§11): checks"), vec!["7", "11"]);
    assert_eq!(cited_sections(" §8.1."), vec!["8.1"]);
    assert_eq!(cited_sections(" section 11)."), vec!["11"]);
    assert!(cited_sections("](docs/MODEL.md)").is_empty());
    let s = model_sections("# Title\n## §1 Frames\n### §8.1 The cone\n```\n## §99 fenced\n```\n");
    assert_eq!(s.into_iter().collect::<Vec<_>>(), vec!["1".to_string(), "8.1".to_string()]);
}
