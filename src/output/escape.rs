//! One escaper for the markup glenosim writes (VTK XML, ParaView `.pvd`, the HTML report):
//! the five characters that XML and HTML treat specially become character references, so a
//! name or message can sit in element text and in a double- or single-quoted attribute alike.

/// `&`, `<`, `>`, `"` and `'` as `&amp;`, `&lt;`, `&gt;`, `&quot;` and `&#39;` (the numeric form
/// of the apostrophe: valid in XML 1.0 and in HTML, unlike `&apos;` in old HTML).
pub fn escape_markup(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    for c in text.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&#39;"),
            c => out.push(c),
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_five_special_characters_become_references_and_the_rest_stays() {
        assert_eq!(escape_markup(r#"a<b>&"c"'d' σ 30°"#), "a&lt;b&gt;&amp;&quot;c&quot;&#39;d&#39; σ 30°");
        assert_eq!(escape_markup("&amp;"), "&amp;amp;");
    }
}
