//! The self-contained HTML page: template, style and script are embedded at
//! compile time; the data goes in as JSON inside
//! `<script type="application/json" id="report-data">`.

use super::{ReportData, ReportError};
use serde::Serialize;
use std::path::Path;

const TEMPLATE: &str = include_str!("assets/report.html");
const STYLE: &str = include_str!("assets/report.css");
const SCRIPT: &str = include_str!("assets/report.js");

/// The data of one report page: the compass gait's [`ReportData`] or the
/// SLIP runner's [`super::slip::SlipReportData`] (its `model.kind = "slip"`
/// selects the hopper's drawing in the one script).
pub trait Page: Serialize {
    /// The page title (plain text).
    fn title(&self) -> &str;
    /// Checks everything the page relies on; the error names the first bad field.
    fn validate(&self) -> Result<(), ReportError>;
}

impl Page for ReportData {
    fn title(&self) -> &str {
        &self.title
    }
    fn validate(&self) -> Result<(), ReportError> {
        ReportData::validate(self)
    }
}

/// Renders the report page. Same data, same bytes: nothing in the page
/// depends on the clock or the machine.
///
/// The JSON is escaped so that no string in the data can end the script
/// element: `<`, `>` and `&` become `\u003c`, `\u003e`, `\u0026` (still valid
/// JSON that parses to the same strings), and U+2028/U+2029 are escaped too.
pub fn render_html<D: Page>(data: &D) -> Result<String, ReportError> {
    data.validate()?;
    let json = escape_json_for_script(&serde_json::to_string(data)?);
    let mut page = String::with_capacity(TEMPLATE.len() + STYLE.len() + SCRIPT.len() + json.len());
    // The placeholders are each on a line of their own in the template and
    // are replaced in one pass, so text in the data can never be mistaken for one.
    for line in TEMPLATE.split_inclusive('\n') {
        match line.trim() {
            "/*@STYLE@*/" => page.push_str(STYLE),
            "/*@SCRIPT@*/" => page.push_str(SCRIPT),
            "@DATA@" => {
                page.push_str(&json);
                page.push('\n');
            }
            _ if line.contains("@TITLE@") => {
                page.push_str(&line.replace("@TITLE@", &escape_html_text(data.title())))
            }
            _ => page.push_str(line),
        }
    }
    Ok(page)
}

/// Renders the page and writes it to `path` atomically: the bytes go to a
/// temporary file beside `path`, which is then renamed over it, so a reader
/// never sees half a report.
pub fn write_html<D: Page>(data: &D, path: impl AsRef<Path>) -> Result<(), ReportError> {
    let path = path.as_ref();
    let page = render_html(data)?;
    crate::output::write_atomic(path, page.as_bytes()).map_err(|source| ReportError::Io {
        path: path.to_path_buf(),
        source,
    })
}

/// Makes serialised JSON safe to place between `<script>` and `</script>`.
fn escape_json_for_script(json: &str) -> String {
    let mut out = String::with_capacity(json.len() + json.len() / 32);
    for c in json.chars() {
        match c {
            '<' => out.push_str("\\u003c"),
            '>' => out.push_str("\\u003e"),
            '&' => out.push_str("\\u0026"),
            '\u{2028}' => out.push_str("\\u2028"),
            '\u{2029}' => out.push_str("\\u2029"),
            _ => out.push(c),
        }
    }
    out
}

/// Escapes text for an HTML text node (the `<title>` and heading).
fn escape_html_text(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    for c in text.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&#39;"),
            _ => out.push(c),
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn escaped_json_has_no_angle_brackets_and_parses_back() {
        let raw = serde_json::to_string(&["</script><!--", "a&b", "\u{2028}"]).unwrap();
        let escaped = escape_json_for_script(&raw);
        assert!(!escaped.contains('<') && !escaped.contains('>') && !escaped.contains('&'));
        let back: Vec<String> = serde_json::from_str(&escaped).unwrap();
        assert_eq!(back, ["</script><!--", "a&b", "\u{2028}"]);
    }

    #[test]
    fn html_text_is_escaped() {
        assert_eq!(escape_html_text("<b>&\"'"), "&lt;b&gt;&amp;&quot;&#39;");
    }
}
