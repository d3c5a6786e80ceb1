//! The pieces of a self-contained HTML page (inline SVG, no network).

/// `&`, `<`, `>` and `"` as HTML entities: a robot's name goes into the
/// report as text.
pub fn html_text(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

/// A page's head and the opening of its body, titled `title`.
pub fn page_head(title: &str) -> String {
    format!(
        "<!doctype html><html lang=\"en\"><head><meta charset=\"utf-8\"><title>{}</title><style>body{{font-family:sans-serif;max-width:960px;margin:2em auto;color:#222}}table{{border-collapse:collapse;margin:1em 0}}td,th{{border:1px solid #bbb;padding:4px 10px;text-align:right}}td:first-child,th:first-child{{text-align:left}}svg{{max-width:100%;height:auto}}</style></head><body>",
        html_text(title)
    )
}

/// A table: its header cells (HTML) and rows of cells (text, escaped).
pub fn table(header: &[&str], rows: &[Vec<String>]) -> String {
    let mut h = String::from("<table><tr>");
    for c in header {
        h += &format!("<th>{c}</th>");
    }
    h += "</tr>";
    for r in rows {
        h += "<tr>";
        for c in r {
            h += &format!("<td>{}</td>", html_text(c));
        }
        h += "</tr>";
    }
    h + "</table>"
}
