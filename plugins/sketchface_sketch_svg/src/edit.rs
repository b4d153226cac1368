//! Writing strokes back into an SVG in place: the element a region's
//! stroke was read from gets the new geometry (in its own coordinates, under
//! every transform and the viewBox it sits in), every other byte of the file
//! stays as it was: other strokes, layers and groups, the reference image,
//! text, Inkscape's and sodipodi's attributes and namespaces, the size.

use std::collections::HashMap;
use std::ops::Range;
use std::path::Path;

use sketchface_core::{Error, Result, Stroke, Vec2};

use crate::{Found, Map, SVG, parse_xml, strokes_of};

/// The id of the element the writer adds to learn the transform of the
/// document's root (where a region that has no stroke yet gets one).
const PROBE: &str = "sketchface-probe";

/// Attributes that describe a shape's geometry, dropped when the element
/// becomes a path.
const GEOMETRY: [&str; 14] = ["d", "points", "x", "y", "width", "height", "rx", "ry", "cx", "cy", "r", "x1", "y1", "x2"];

/// sodipodi's and Inkscape's attributes that would make Inkscape redraw
/// the element from its own description (an arc's or star's parameters, a
/// path effect's original path) instead of the new path, or that describe
/// the old path's nodes.
const REDRAWN: [(&str, &[&str]); 2] = [
    (
        "http://sodipodi.sourceforge.net/DTD/sodipodi-0.dtd",
        &[
            "type",
            "nodetypes",
            "cx",
            "cy",
            "rx",
            "ry",
            "start",
            "end",
            "open",
            "arc-type",
            "sides",
            "r1",
            "r2",
            "arg1",
            "arg2",
            "argument",
            "revolution",
            "radius",
            "expansion",
            "t0",
        ],
    ),
    ("http://www.inkscape.org/namespaces/inkscape", &["original-d", "path-effect", "flatsided", "rounded", "randomized"]),
];

/// A new SVG over an image of `image` pixels holding `strokes`.
pub(crate) fn new_file(image: (u32, u32), strokes: &[Stroke]) -> Result<String> {
    let (w, h) = image;
    let empty = format!("<svg xmlns=\"{SVG}\" width=\"{w}\" height=\"{h}\" viewBox=\"0 0 {w} {h}\">\n</svg>\n");
    edit(&empty, Path::new("new stroke file"), strokes)
}

/// `text` with each of `strokes` in place of its region's strokes.
pub(crate) fn edit(text: &str, path: &Path, strokes: &[Stroke]) -> Result<String> {
    let ctx = path.display().to_string();
    for s in strokes {
        s.validate(&ctx)?;
    }
    // A closed stroke drawn back to where it began (a mouth drawn as one
    // loop) ends on its first point: the path's `Z` closes it, and the
    // reader drops a last point on the first, so it is not written twice.
    let strokes: Vec<Stroke> = strokes.iter().map(without_closing_point).collect();
    let strokes = &strokes[..];
    let doc = parse_xml(text, path)?;
    let root = doc.root_element();
    if root.tag_name().name() != "svg" {
        return Err(Error::parse(path, None, "not an SVG: its root element is not <svg>", "write strokes into an SVG file"));
    }
    // Where new elements go: before the root's end tag (a root written as
    // `<svg .../>` is opened first).
    let r = root.range();
    let qname = &text[r.start + 1..r.start + 1 + qname_len(text, r.start + 1)];
    let (text, root_end) = if text[..r.end].ends_with("/>") {
        let mut t = text.to_owned();
        t.replace_range(r.end - 2..r.end, &format!(">\n</{qname}>"));
        (std::borrow::Cow::Owned(t), r.end)
    } else {
        (std::borrow::Cow::Borrowed(text), text[..r.end].rfind("</").unwrap_or(r.end))
    };
    let text: &str = &text;
    let doc = parse_xml(text, path)?;
    // A probe at the root tells its transform (viewBox, size). Every
    // element before it lies where it lies in `text`.
    let mut probed = text.to_owned();
    probed.insert_str(root_end, &format!("<path id=\"{PROBE}\" d=\"M 0 0 L 1 0\" fill=\"none\" stroke=\"#000\"/>"));
    let (found, elements) = strokes_of(&probed, path, true)?;
    // An id on two elements cannot say which one to edit.
    let mut count: HashMap<&str, usize> = HashMap::new();
    for n in doc.descendants().filter(|n| n.is_element()) {
        if let Some(id) = n.attribute("id") {
            *count.entry(id).or_default() += 1;
        }
    }
    let ranges: HashMap<String, Range<usize>> =
        elements.into_iter().filter(|(id, _)| id != PROBE && count.get(id.as_str()).is_none_or(|&c| c == 1)).collect();
    let root_map = found.iter().find(|f| f.element == PROBE).map(|f| f.transform).ok_or_else(|| {
        Error::invalid(ctx.clone(), "the document's root draws nothing (hidden or zero-sized)", "give the <svg> a size and make it visible")
    })?;
    let mut edits: Vec<(Range<usize>, String)> = Vec::new();
    for s in strokes {
        let mut mine: Vec<&Found> = Vec::new();
        for f in found.iter().filter(|f| f.stroke.region == s.region && f.element != PROBE) {
            if !mine.iter().any(|m| m.element == f.element) {
                mine.push(f);
            }
        }
        let Some((first, rest)) = mine.split_first() else {
            let local = local_points(&s.points, &root_map, &ctx, &s.region)?;
            let id = fresh_id(&doc, &s.region);
            edits.push((
                root_end..root_end,
                format!(
                    "  <path id=\"{id}\" data-region=\"{}\" style=\"fill:none;stroke:#ff8c1e;stroke-width:2\" d=\"{}\"/>\n",
                    escape(&s.region),
                    path_data(&local, s.closed)
                ),
            ));
            continue;
        };
        for f in &mine {
            if !ranges.contains_key(&f.element) {
                return Err(Error::invalid(
                    format!("{ctx}: region `{}`", s.region),
                    "its stroke is drawn by an element that cannot be edited in place (a <use> clone, or an id used twice)",
                    "draw the region's stroke as a path with a unique id, or save it in a separate stroke file",
                ));
            }
        }
        let node = element_at(&doc, &ranges[&first.element]).ok_or_else(|| bug(&ctx))?;
        let local = local_points(&s.points, &first.transform, &ctx, &s.region)?;
        edits.extend(reshape(text, node, &local, s.closed));
        for f in rest {
            let r = ranges[&f.element].clone();
            // With the indentation before it, when the element has a line of its own.
            let line = text[..r.start].rfind('\n').map_or(0, |k| k + 1);
            let start = if text[line..r.start].trim().is_empty() && line > 0 { line - 1 } else { r.start };
            edits.push((start..r.end, String::new()));
        }
    }
    edits.sort_by_key(|(r, _)| std::cmp::Reverse((r.start, r.end)));
    let mut out = text.to_owned();
    for (r, s) in edits {
        out.replace_range(r, &s);
    }
    check(&out, path, &found, strokes)?;
    Ok(out)
}

/// A closed stroke without the points at its end that lie on its first
/// (within 1e-3 px, the writer's own check); an open one as it is.
fn without_closing_point(s: &Stroke) -> Stroke {
    let mut s = s.clone();
    while s.closed && s.points.len() > 3 && (s.points[s.points.len() - 1] - s.points[0]).norm() <= 1e-3 {
        s.points.pop();
    }
    s
}

fn element_at<'a, 'i>(doc: &'a usvg::roxmltree::Document<'i>, range: &Range<usize>) -> Option<usvg::roxmltree::Node<'a, 'i>> {
    doc.descendants().find(|n| n.is_element() && n.range() == *range)
}

fn bug(ctx: &str) -> Error {
    Error::invalid(ctx.to_owned(), "an element read a moment ago was not found again", "report this bug with the file")
}

/// Pixels to the element's own coordinates: the inverse of `t`.
fn local_points(points: &[Vec2], t: &Map, ctx: &str, region: &str) -> Result<Vec<Vec2>> {
    let det = t.0 * t.3 - t.2 * t.1;
    if !(det.abs() > 1e-12 && det.is_finite()) {
        return Err(Error::invalid(
            format!("{ctx}: region `{region}`"),
            "its element sits under a transform that flattens it (scale 0)",
            "remove the transform from the element or its group",
        ));
    }
    Ok(points
        .iter()
        .map(|p| {
            let (x, y) = (p.x - t.4, p.y - t.5);
            Vec2::new((t.3 * x - t.2 * y) / det, (-t.1 * x + t.0 * y) / det)
        })
        .collect())
}

fn number(v: f64) -> String {
    let s = format!("{v:.5}");
    let s = s.trim_end_matches('0').trim_end_matches('.');
    if s == "-0" || s.is_empty() { "0".to_owned() } else { s.to_owned() }
}

fn path_data(points: &[Vec2], closed: bool) -> String {
    let mut d = String::new();
    for (k, p) in points.iter().enumerate() {
        d += if k == 0 {
            "M "
        } else if k == 1 {
            " L "
        } else {
            " "
        };
        d += &format!("{},{}", number(p.x), number(p.y));
    }
    if closed {
        d += " Z";
    }
    d
}

fn escape(s: &str) -> String {
    s.replace('&', "&amp;").replace('"', "&quot;").replace('<', "&lt;").replace('>', "&gt;")
}

/// An id no element has: the region's name, or it numbered.
fn fresh_id(doc: &usvg::roxmltree::Document, region: &str) -> String {
    let taken = |id: &str| doc.descendants().any(|n| n.attribute("id") == Some(id));
    let base: String = region.chars().map(|c| if c.is_alphanumeric() || c == '_' || c == '-' { c } else { '_' }).collect();
    let base = if base.starts_with(|c: char| c.is_alphabetic() || c == '_') { base } else { format!("stroke_{base}") };
    if !taken(&base) {
        return base;
    }
    (2..).map(|k| format!("{base}-{k}")).find(|id| !taken(id)).unwrap_or(base)
}

/// The edits that give `node` the new geometry: a path's `d` replaced; a
/// polyline's or polygon's `points` when its closedness stays; any other
/// shape becomes a path with the same attributes less its geometry (the new
/// `d` where the first of them was).
fn reshape(text: &str, node: usvg::roxmltree::Node, points: &[Vec2], closed: bool) -> Vec<(Range<usize>, String)> {
    let tag = node.tag_name().name();
    let mut edits = Vec::new();
    let keeps_points = (tag == "polyline" && !closed) || (tag == "polygon" && closed);
    let geometry = |a: &usvg::roxmltree::Attribute| {
        a.namespace().is_none() && !keeps_points && (GEOMETRY.contains(&a.name()) || (tag == "line" && a.name() == "y2"))
    };
    let redrawn =
        |a: &usvg::roxmltree::Attribute| REDRAWN.iter().any(|(uri, names)| a.namespace() == Some(*uri) && names.contains(&a.name()));
    let mut placed = false;
    for a in node.attributes() {
        if keeps_points && a.namespace().is_none() && a.name() == "points" {
            let pts: Vec<String> = points.iter().map(|p| format!("{},{}", number(p.x), number(p.y))).collect();
            edits.push((a.range_value(), pts.join(" ")));
        } else if geometry(&a) && !placed {
            edits.push((a.range(), format!("d=\"{}\"", path_data(points, closed))));
            placed = true;
        } else if geometry(&a) || redrawn(&a) {
            // With the whitespace before it.
            let r = a.range();
            let start = text[..r.start].trim_end().len();
            edits.push((start..r.end, String::new()));
        }
    }
    if !keeps_points {
        let start = node.range().start + 1;
        let name_end = start + qname_len(text, start);
        if !placed {
            edits.push((name_end..name_end, format!(" d=\"{}\"", path_data(points, closed))));
        }
        if tag != "path" {
            let new = text[start..name_end].rsplit_once(':').map_or("path".to_owned(), |(p, _)| format!("{p}:path"));
            edits.push((start..name_end, new.clone()));
            let r = node.range();
            if !text[..r.end].ends_with("/>")
                && let Some(close) = text[..r.end].rfind("</")
            {
                edits.push((close + 2..r.end - 1, new));
            }
        }
    }
    edits
}

fn qname_len(text: &str, at: usize) -> usize {
    text[at..].find(|c: char| c.is_whitespace() || c == '/' || c == '>').unwrap_or(0)
}

/// Reads the edited text back: each written region has exactly its new
/// stroke, every other region the strokes it had.
fn check(out: &str, path: &Path, before: &[Found], written: &[Stroke]) -> Result<()> {
    let after: Vec<Stroke> = strokes_of(out, path, false)?.0.into_iter().map(|f| f.stroke).collect();
    let ctx = path.display().to_string();
    let fail = |what: String| {
        Err(Error::invalid(
            ctx.clone(),
            format!("writing the strokes in place would {what}; the file is left as it was"),
            "report this bug with the file; meanwhile save the strokes into a separate stroke file",
        ))
    };
    for s in written {
        let mine: Vec<&Stroke> = after.iter().filter(|a| a.region == s.region).collect();
        let same = mine.len() == 1
            && mine[0].closed == s.closed
            && mine[0].points.len() == s.points.len()
            && mine[0].points.iter().zip(&s.points).all(|(a, b)| (a - b).norm() <= 1e-3);
        if !same {
            return fail(format!("not give region `{}` its new stroke", s.region));
        }
    }
    let others =
        |list: Vec<&Stroke>| list.into_iter().filter(|x| !written.iter().any(|w| w.region == x.region)).cloned().collect::<Vec<_>>();
    let kept_before = others(before.iter().filter(|f| f.element != PROBE).map(|f| &f.stroke).collect());
    let kept_after = others(after.iter().collect());
    if kept_before != kept_after {
        return fail("change the strokes of other regions".into());
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn strokes(text: &str) -> Vec<Stroke> {
        strokes_of(text, Path::new("t.svg"), false).unwrap().0.into_iter().map(|f| f.stroke).collect()
    }

    fn stroke(region: &str, pts: &[(f64, f64)], closed: bool) -> Stroke {
        Stroke { region: region.into(), points: pts.iter().map(|&(x, y)| Vec2::new(x, y)).collect(), closed }
    }

    #[test]
    fn a_closed_stroke_drawn_back_to_its_start_is_written_in_place() {
        // As the monitor's pen draws a mouth: one loop, its last point on
        // its first (issue 37: "not saved: ... would not give region
        // `mouth` its new stroke").
        let svg = r##"<svg xmlns="http://www.w3.org/2000/svg" width="1024" height="1024" viewBox="0 0 1024 1024">
  <image href="render.png" width="1024" height="1024"/>
  <path id="mouth" d="M 400,600 L 500,620 L 600,600" style="fill:none;stroke:#f80"/>
  <path id="brow_l" d="M 550,300 L 650,290" style="fill:none;stroke:#f80"/>
</svg>
"##;
        for closing in [0.0, 1e-6, 4e-4] {
            let mut pts: Vec<(f64, f64)> = (0..40)
                .map(|k| {
                    let a = std::f64::consts::TAU * k as f64 / 40.0;
                    (512.0 + 90.0 * a.cos(), 620.0 + 25.0 * a.sin())
                })
                .collect();
            pts.push((pts[0].0 + closing, pts[0].1));
            let drawn = stroke("mouth", &pts, true);
            let out = edit(svg, Path::new("t.svg"), std::slice::from_ref(&drawn)).unwrap();
            let back = strokes(&out);
            let mouth: Vec<&Stroke> = back.iter().filter(|s| s.region == "mouth").collect();
            assert_eq!(mouth.len(), 1);
            assert!(mouth[0].closed && mouth[0].points.len() == 40, "{} points", mouth[0].points.len());
            assert!(mouth[0].points.iter().zip(&drawn.points).all(|(a, b)| (a - b).norm() < 1e-3));
            assert!(out.contains("render.png") && back.iter().any(|s| s.region == "brow_l"));
        }
    }

    #[test]
    fn a_stroke_under_transforms_and_a_viewbox_is_written_in_its_own_coordinates() {
        let svg = r##"<svg xmlns="http://www.w3.org/2000/svg" width="1024" height="1024" viewBox="0 0 512 512">
  <g transform="translate(100,0) rotate(30)">
    <path id="mouth" d="M 0 100 C 10 90 30 90 40 100" fill="none" stroke="red"/>
  </g>
  <polyline id="brow_l" points="10,20 30,20 50,25" fill="none" stroke="red"/>
</svg>
"##;
        let new = stroke("mouth", &[(300.0, 400.0), (350.0, 380.0), (400.0, 400.0)], false);
        let out = edit(svg, Path::new("t.svg"), std::slice::from_ref(&new)).unwrap();
        let back = strokes(&out);
        assert_eq!(back.len(), 2);
        assert_eq!(back[0].region, "mouth");
        for (a, b) in back[0].points.iter().zip(&new.points) {
            assert!((a - b).norm() < 1e-3, "{a} {b}");
        }
        // Only the path's `d` changed: the group and the other stroke are the same bytes.
        assert!(out.contains("<g transform=\"translate(100,0) rotate(30)\">"));
        assert!(out.contains(r#"<polyline id="brow_l" points="10,20 30,20 50,25" fill="none" stroke="red"/>"#));
        assert_eq!(back[1], strokes(svg)[1]);
        // A region the file lacks is added at the root, in the viewBox's units.
        let eye = stroke("eye_r", &[(600.0, 400.0), (640.0, 390.0), (680.0, 400.0)], true);
        let out2 = edit(&out, Path::new("t.svg"), std::slice::from_ref(&eye)).unwrap();
        assert!(out2.contains("d=\"M 300,200 L 320,195 340,200 Z\""), "{out2}");
        let back2 = strokes(&out2);
        assert_eq!(back2.len(), 3);
        assert!(back2[2].closed && (back2[2].points[1] - eye.points[1]).norm() < 1e-3);
        assert!(out2.starts_with(&out[..out.rfind("</svg>").unwrap()]));
    }

    #[test]
    fn shapes_become_paths_and_extra_elements_of_the_region_go() {
        let svg = r##"<svg xmlns="http://www.w3.org/2000/svg" xmlns:sodipodi="http://sodipodi.sourceforge.net/DTD/sodipodi-0.dtd" xmlns:inkscape="http://www.inkscape.org/namespaces/inkscape" width="100" height="100">
  <g id="mouth" inkscape:label="mouth">
    <ellipse cx="50" cy="50" rx="20" ry="10" style="fill:none;stroke:#000"/>
    <path d="M 0 0 L 10 10" style="fill:none;stroke:#000"/>
  </g>
  <path sodipodi:type="arc" sodipodi:cx="20" sodipodi:cy="20" sodipodi:rx="5" sodipodi:ry="5" d="M 25 20 A 5 5 0 1 1 15 20 A 5 5 0 1 1 25 20 Z" inkscape:label="eye_l" style="fill:none;stroke:#000" sodipodi:insensitive="true"/>
  <polygon id="eye_r" points="1,1 2,1 2,2" fill="none" stroke="#000"></polygon>
</svg>"##;
        let mouth = stroke("mouth", &[(30.0, 50.0), (50.0, 60.0), (70.0, 50.0)], false);
        let eye_l = stroke("eye_l", &[(15.0, 20.0), (20.0, 18.0), (25.0, 20.0)], false);
        let eye_r = stroke("eye_r", &[(60.0, 20.0), (65.0, 18.0), (70.0, 20.0)], false);
        let out = edit(svg, Path::new("t.svg"), &[mouth.clone(), eye_l, eye_r]).unwrap();
        let back = strokes(&out);
        assert_eq!(back.iter().map(|s| s.region.as_str()).collect::<Vec<_>>(), vec!["mouth", "eye_l", "eye_r"]);
        // The ellipse is a path now, keeping its style; the second path of the region is gone.
        assert!(out.contains("<path d=\"M 30,50 L 50,60 70,50\" style=\"fill:none;stroke:#000\"/>"), "{out}");
        assert!(!out.contains("M 0 0 L 10 10") && !out.contains("ellipse"));
        // The arc's own description is dropped (Inkscape would redraw it), the lock kept.
        assert!(!out.contains("sodipodi:cx") && !out.contains("sodipodi:type") && out.contains("sodipodi:insensitive=\"true\""));
        // A polygon that is now open is a path, its end tag too.
        assert!(out.contains("<path id=\"eye_r\" d=\"M 60,20 L 65,18 70,20\" fill=\"none\" stroke=\"#000\"></path>"), "{out}");
        assert!(out.contains("xmlns:sodipodi=") && out.contains("<g id=\"mouth\" inkscape:label=\"mouth\">"));
    }

    #[test]
    fn clones_and_new_files() {
        let svg = r##"<svg xmlns="http://www.w3.org/2000/svg" xmlns:xlink="http://www.w3.org/1999/xlink" width="100" height="100">
  <defs><path id="p" d="M 0 0 L 10 10"/></defs>
  <use id="mouth" xlink:href="#p" stroke="#000"/>
</svg>"##;
        let e = edit(svg, Path::new("t.svg"), &[stroke("mouth", &[(1.0, 1.0), (5.0, 5.0)], false)]).unwrap_err().to_string();
        assert!(e.contains("cannot be edited in place") && e.contains("t.svg"), "{e}");
        let out = new_file((640, 480), &[stroke("brow_l", &[(1.0, 2.0), (3.5, 4.0)], false)]).unwrap();
        assert!(out.contains("width=\"640\"") && out.contains("d=\"M 1,2 L 3.5,4\""), "{out}");
        assert_eq!(strokes(&out)[0].region, "brow_l");
        // A self-closing root is opened.
        let out = edit(
            r#"<svg xmlns="http://www.w3.org/2000/svg" width="9" height="9"/>"#,
            Path::new("t.svg"),
            &[stroke("x", &[(1.0, 1.0), (2.0, 2.0)], false)],
        )
        .unwrap();
        assert_eq!(strokes(&out).len(), 1);
    }
}
