//! Sketch source plugin `sketch.svg`: the file an artist draws in Inkscape
//! (or any SVG editor) over a reference render.
//!
//! Parsed with usvg: `<path>`, `<polyline>`, `<polygon>`, `<line>`,
//! `<rect>`, `<circle>` and `<ellipse>` all become paths; curves are
//! flattened (0.1 px tolerance); every transform and the `viewBox` are
//! applied, so points come out in the SVG's viewport units, which are the
//! render's pixels when the document has the render's size (Inkscape does
//! this when you open the PNG). Embedded images (the render itself) are
//! ignored. Each subpath is one stroke; a closed subpath (`z`) is a closed
//! stroke. The region, strongest first: the element's `data-region`, an
//! enclosing group's `data-region`, the element's name in Inkscape's
//! Objects panel (`inkscape:label`) or its `<title>`, its `id` unless an
//! editor made it up (`path1234`, `layer1`), then the nearest enclosing
//! group's or layer's label, title or id. Elements with none (the
//! background) are skipped.

use std::collections::HashMap;
use std::path::Path;
use std::sync::Arc;

use sketchface_core::{Error, Registry, Result, SketchSource, Stroke, Vec2};

mod edit;

/// Registers `sketch.svg`.
pub fn plugin(registry: &mut Registry) {
    registry.register_sketch_source(Arc::new(SvgStrokes));
}

/// The SVG stroke reader.
#[derive(Clone, Copy, Debug, Default)]
pub struct SvgStrokes;

/// Curve flattening tolerance, in pixels.
const TOLERANCE: f64 = 0.1;

type Map = (f64, f64, f64, f64, f64, f64);

fn apply(t: &Map, p: (f32, f32)) -> Vec2 {
    let (x, y) = (p.0 as f64, p.1 as f64);
    Vec2::new(t.0 * x + t.2 * y + t.4, t.1 * x + t.3 * y + t.5)
}

fn subdivisions(chord_and_control: f64) -> usize {
    ((chord_and_control / TOLERANCE).sqrt().ceil() as usize).clamp(1, 256)
}

/// Subpaths of a usvg path as polylines `(points, closed)`, in user space.
fn flatten(path: &usvg::tiny_skia_path::Path, t: &Map) -> Vec<(Vec<Vec2>, bool)> {
    use usvg::tiny_skia_path::PathSegment as S;
    let mut out = Vec::new();
    let mut cur: Vec<Vec2> = Vec::new();
    let mut last = Vec2::zeros();
    let flush = |cur: &mut Vec<Vec2>, out: &mut Vec<(Vec<Vec2>, bool)>, closed: bool| {
        if !cur.is_empty() {
            let mut pts = std::mem::take(cur);
            if closed && pts.len() > 1 && (pts[0] - pts[pts.len() - 1]).norm() < 1e-9 {
                pts.pop();
            }
            out.push((pts, closed));
        }
    };
    for seg in path.segments() {
        match seg {
            S::MoveTo(p) => {
                flush(&mut cur, &mut out, false);
                last = apply(t, (p.x, p.y));
                cur.push(last);
            }
            S::LineTo(p) => {
                last = apply(t, (p.x, p.y));
                cur.push(last);
            }
            S::QuadTo(c, p) => {
                let (c, e) = (apply(t, (c.x, c.y)), apply(t, (p.x, p.y)));
                let n = subdivisions(((c - last).norm() + (e - c).norm()) * 0.25);
                for k in 1..=n {
                    let u = k as f64 / n as f64;
                    cur.push(last * (1.0 - u).powi(2) + c * (2.0 * u * (1.0 - u)) + e * u * u);
                }
                last = e;
            }
            S::CubicTo(c1, c2, p) => {
                let (c1, c2, e) = (apply(t, (c1.x, c1.y)), apply(t, (c2.x, c2.y)), apply(t, (p.x, p.y)));
                let n = subdivisions(((c1 - last).norm() + (c2 - c1).norm() + (e - c2).norm()) * 0.25);
                for k in 1..=n {
                    let u = k as f64 / n as f64;
                    let v = 1.0 - u;
                    cur.push(last * v.powi(3) + c1 * (3.0 * u * v * v) + c2 * (3.0 * u * u * v) + e * u.powi(3));
                }
                last = e;
            }
            S::Close => flush(&mut cur, &mut out, true),
        }
    }
    flush(&mut cur, &mut out, false);
    out
}

/// The names an element carries besides its id.
#[derive(Clone, Debug, Default)]
struct Names {
    /// `data-region`: says which region, and outranks everything.
    region: Option<String>,
    /// Inkscape's label (the Objects panel's name, `inkscape:label`) or the
    /// element's `<title>`.
    label: Option<String>,
}

const INKSCAPE: &str = "http://www.inkscape.org/namespaces/inkscape";

/// What [`region_attributes`] finds: the text usvg is given (ids inserted),
/// the names elements carry by id, and where each element with an id (its
/// own or an inserted one) lies in the original text.
struct Attributed {
    text: String,
    names: HashMap<String, Names>,
    elements: HashMap<String, std::ops::Range<usize>>,
}

/// The tags usvg turns into paths: the elements a stroke can come from.
const DRAWN: [&str; 7] = ["path", "polyline", "polygon", "line", "rect", "circle", "ellipse"];

const SVG: &str = "http://www.w3.org/2000/svg";

/// Parses `text` as XML, naming the file and line when it is not.
fn parse_xml<'a>(text: &'a str, path: &Path) -> Result<usvg::roxmltree::Document<'a>> {
    usvg::roxmltree::Document::parse(text).map_err(|e| {
        if matches!(e, usvg::roxmltree::Error::UnexpectedEndOfStream | usvg::roxmltree::Error::UnclosedRootNode) {
            // No position in the error: the file stops at its last line.
            let last = text.lines().count().max(1);
            return Error::parse(
                path,
                Some(last),
                "not a well-formed SVG: the file ends before its elements are closed (saved half-way?)",
                "save the drawing again (the watcher runs the job when the file is complete)",
            );
        }
        let pos = e.pos();
        Error::parse(path, Some(pos.row as usize), format!("not a well-formed SVG: {e}"), "save the drawing again as plain or Inkscape SVG")
    })
}

/// Collects the names elements carry by element id (`data-region`,
/// `inkscape:label`, `<title>`), giving ids to named elements that had
/// none (so usvg keeps them findable), and with `every_drawn` to every
/// drawn element (so a writer can find the element a stroke came from).
fn region_attributes(text: &str, path: &Path, every_drawn: bool) -> Result<Attributed> {
    let doc = parse_xml(text, path)?;
    let mut names = HashMap::new();
    let mut elements = HashMap::new();
    // Insert ids where a named element has none; positions from the end.
    let mut inserts: Vec<(usize, String)> = Vec::new();
    let mut fresh = 0usize;
    let clean = |s: &str| Some(s.trim().to_owned()).filter(|s| !s.is_empty());
    for node in doc.descendants().filter(|n| n.is_element()) {
        let region = node.attribute("data-region").and_then(clean);
        let title = node.children().find(|c| c.has_tag_name("title")).and_then(|t| t.text()).and_then(clean);
        let label = node.attribute((INKSCAPE, "label")).and_then(clean).or(title);
        let drawn = node.tag_name().namespace() == Some(SVG) && DRAWN.contains(&node.tag_name().name());
        if let Some(id) = node.attribute("id") {
            elements.entry(id.to_owned()).or_insert(node.range());
        }
        if region.is_none() && label.is_none() && !(every_drawn && drawn) {
            continue;
        }
        let id = match node.attribute("id") {
            Some(id) => id.to_owned(),
            None => {
                fresh += 1;
                let id = format!("sketchface-region-{fresh}");
                // After "<tagname".
                let start = node.range().start;
                let name_len = text[start + 1..].find(|c: char| c.is_whitespace() || c == '/' || c == '>').unwrap_or(0);
                inserts.push((start + 1 + name_len, format!(" id=\"{id}\"")));
                elements.insert(id.clone(), node.range());
                id
            }
        };
        if region.is_some() || label.is_some() {
            names.insert(id, Names { region, label });
        }
    }
    let mut out = text.to_owned();
    inserts.sort_by_key(|i| std::cmp::Reverse(i.0));
    for (at, s) in inserts {
        out.insert_str(at, &s);
    }
    Ok(Attributed { text: out, names, elements })
}

/// Whether an id is one an editor made up (Inkscape's `path1234`,
/// `layer1`, `g56`, `rect7-3`): it names nothing.
fn generated_id(id: &str) -> bool {
    const TAGS: [&str; 14] =
        ["path", "layer", "g", "rect", "circle", "ellipse", "polyline", "polygon", "line", "text", "tspan", "image", "use", "svg"];
    let Some(tag) = TAGS.iter().filter(|t| id.starts_with(**t)).max_by_key(|t| t.len()) else { return false };
    let rest = &id[tag.len()..];
    !rest.is_empty() && rest.starts_with(|c: char| c.is_ascii_digit()) && rest.chars().all(|c| c.is_ascii_digit() || c == '-')
}

/// What a group passes down: the nearest enclosing `data-region`, and the
/// nearest enclosing name (label, title or an id that is not generated).
#[derive(Clone, Copy, Default)]
struct Inherited<'a> {
    region: Option<&'a str>,
    name: Option<&'a str>,
}

/// An element's region, strongest first: its own `data-region`, an
/// enclosing group's `data-region`, its own label or title, its own id
/// (unless generated), the nearest enclosing group's label, title or id.
/// A stroke as read, with the element it came from and that element's
/// transform to pixels.
struct Found {
    stroke: Stroke,
    element: String,
    transform: Map,
}

fn walk<'a>(group: &'a usvg::Group, inherited: Inherited<'a>, names: &'a HashMap<String, Names>, out: &mut Vec<Found>) {
    let own = |id: &'a str| -> (Option<&'a str>, Option<&'a str>) {
        let n = names.get(id);
        let region = n.and_then(|n| n.region.as_deref());
        let name = n
            .and_then(|n| n.label.as_deref())
            .or((!id.is_empty() && !id.starts_with("sketchface-region-") && !generated_id(id)).then_some(id));
        (region, name)
    };
    let (region, name) = own(group.id());
    let inherited = Inherited { region: region.or(inherited.region), name: name.or(inherited.name) };
    for node in group.children() {
        match node {
            usvg::Node::Group(g) => walk(g, inherited, names, out),
            usvg::Node::Path(p) => {
                let (region, name) = own(p.id());
                let Some(region) = region.or(inherited.region).or(name).or(inherited.name) else { continue };
                let t = p.abs_transform();
                let map = (t.sx as f64, t.ky as f64, t.kx as f64, t.sy as f64, t.tx as f64, t.ty as f64);
                for (points, closed) in flatten(p.data(), &map) {
                    out.push(Found {
                        stroke: Stroke { region: region.to_owned(), points, closed },
                        element: p.id().to_owned(),
                        transform: map,
                    });
                }
            }
            _ => {}
        }
    }
}

/// Every stroke of an SVG text, in document order, with the elements they
/// come from (`every_drawn`: every drawn element gets an id, see
/// [`region_attributes`]) and where those elements lie in `text`.
fn strokes_of(text: &str, path: &Path, every_drawn: bool) -> Result<(Vec<Found>, HashMap<String, std::ops::Range<usize>>)> {
    let a = region_attributes(text, path, every_drawn)?;
    // The render the artist drew over is embedded or linked: never load it.
    let options = usvg::Options {
        image_href_resolver: usvg::ImageHrefResolver { resolve_data: Box::new(|_, _, _| None), resolve_string: Box::new(|_, _| None) },
        ..Default::default()
    };
    let tree = usvg::Tree::from_data(a.text.as_bytes(), &options)
        .map_err(|e| Error::parse(path, None, format!("not a usable SVG: {e}"), "save the drawing again as plain or Inkscape SVG"))?;
    let mut found = Vec::new();
    walk(tree.root(), Inherited::default(), &a.names, &mut found);
    Ok((found, a.elements))
}

impl SketchSource for SvgStrokes {
    fn id(&self) -> &'static str {
        "sketch.svg"
    }

    fn description(&self) -> &'static str {
        "SVG drawn over a render (Inkscape): paths and shapes named by data-region, label, title, id or layer; edited in place"
    }

    fn extensions(&self) -> &'static [&'static str] {
        &["svg"]
    }

    fn read(&self, path: &Path) -> Result<Vec<Stroke>> {
        let bytes = std::fs::read(path).map_err(|e| Error::io(path, "cannot read", e))?;
        let text = String::from_utf8(bytes)
            .map_err(|_| Error::parse(path, None, "not a text SVG file (not UTF-8)", "save the drawing as plain SVG"))?;
        let strokes: Vec<Stroke> = strokes_of(&text, path, false)?.0.into_iter().map(|f| f.stroke).collect();
        if strokes.is_empty() {
            return Err(Error::parse(
                path,
                None,
                "no usable stroke: no path, polyline or polygon carries a region name",
                "name each stroke after its region (mouth, eye_l, ...): in Inkscape's Objects panel (its label), its title, its id or a data-region attribute, or put it in a group or layer so named",
            ));
        }
        let ctx = path.display().to_string();
        for s in &strokes {
            s.validate(&ctx)?;
        }
        Ok(strokes)
    }

    /// In place: the element each region's stroke came from gets the new
    /// geometry in its own coordinates; other regions' elements, layers,
    /// images, text, editors' attributes and the document's size are the
    /// same bytes. A region without a stroke gets a `<path>` (its
    /// `data-region` naming it) at the end of the document.
    fn write(&self, path: &Path, old: Option<&[u8]>, strokes: &[Stroke], image: (u32, u32)) -> Result<Vec<u8>> {
        let text = match old {
            None => return Ok(edit::new_file(image, strokes)?.into_bytes()),
            Some(bytes) => std::str::from_utf8(bytes)
                .map_err(|_| Error::parse(path, None, "not a text SVG file (not UTF-8)", "save the drawing as plain SVG"))?,
        };
        Ok(edit::edit(text, path, strokes)?.into_bytes())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn read(text: &str) -> Result<Vec<Stroke>> {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("s.svg");
        std::fs::write(&p, text).unwrap();
        SvgStrokes.read(&p)
    }

    #[test]
    fn elements_transforms_viewbox_and_regions() {
        let svg = r##"<svg xmlns="http://www.w3.org/2000/svg" width="1024" height="1024" viewBox="0 0 512 512">
            <image href="render.png" width="512" height="512"/>
            <polyline id="brow_l" points="10,20 30,20 50,25" fill="none" stroke="red"/>
            <g transform="translate(100,0)"><polygon data-region="mouth" points="0,100 20,90 40,100 20,110" stroke="red"/></g>
            <g id="eye_r"><path d="M 200 200 C 210 190 230 190 240 200" fill="none" stroke="blue"/></g>
            <path d="M 0 0 L 5 5" stroke="black"/>
        </svg>"##;
        let s = read(svg).unwrap();
        assert_eq!(s.iter().map(|s| s.region.as_str()).collect::<Vec<_>>(), vec!["brow_l", "mouth", "eye_r"]);
        // viewBox 512 -> 1024 px doubles every coordinate.
        assert_eq!(s[0].points, vec![Vec2::new(20.0, 40.0), Vec2::new(60.0, 40.0), Vec2::new(100.0, 50.0)]);
        assert!(!s[0].closed && s[1].closed);
        assert_eq!(s[1].points[0], Vec2::new(200.0, 200.0));
        assert_eq!(s[1].points.len(), 4);
        // The cubic is flattened finely and ends at its end point.
        let c = &s[2].points;
        assert!(c.len() > 10 && (c[c.len() - 1] - Vec2::new(480.0, 400.0)).norm() < 1e-3);
        assert!(c.iter().all(|p| p.y <= 400.0 + 1e-3 && p.y >= 370.0));
    }

    #[test]
    fn bad_svgs_are_explained() {
        let e = read("<svg xmlns=\"http://www.w3.org/2000/svg\">\n<path d=\"M 0 0 L 1 1\"").unwrap_err().to_string();
        assert!(e.contains("s.svg:") && e.contains("not a well-formed SVG"), "{e}");
        // A file cut short names its last line.
        let cut = "<svg xmlns=\"http://www.w3.org/2000/svg\">\n<polyline id=\"mouth\"\n points=\"1,2 3,4\"/>\n<g>\n";
        let e = read(cut).unwrap_err().to_string();
        assert!(e.contains("s.svg:4") && e.contains("ends before"), "{e}");
        let e = read(r#"<svg xmlns="http://www.w3.org/2000/svg" width="10" height="10"><rect width="10" height="10"/></svg>"#)
            .unwrap_err()
            .to_string();
        assert!(e.contains("no usable stroke") && e.contains("data-region"), "{e}");
        let e =
            read(r#"<svg xmlns="http://www.w3.org/2000/svg" width="10" height="10"><path id="mouth" d="M 1 1 L 1 1" stroke="red"/></svg>"#);
        assert!(e.is_err());
    }

    /// As Inkscape 1.3 saves a drawing made over a render: a locked
    /// reference layer with the image, strokes named in the Objects panel
    /// (`inkscape:label`), one by its title, one in a group so named, one
    /// by its id, a layer naming its stroke, and a stroke left unnamed.
    pub(super) const INKSCAPE_SVG: &str = r##"<?xml version="1.0" encoding="UTF-8" standalone="no"?>
<!-- Created with Inkscape (http://www.inkscape.org/) -->
<svg
   width="1024"
   height="1024"
   viewBox="0 0 1024 1024"
   version="1.1"
   id="svg1"
   inkscape:version="1.3.2 (091e20e, 2023-11-25)"
   sodipodi:docname="strokes.svg"
   xmlns:inkscape="http://www.inkscape.org/namespaces/inkscape"
   xmlns:sodipodi="http://sodipodi.sourceforge.net/DTD/sodipodi-0.dtd"
   xmlns:xlink="http://www.w3.org/1999/xlink"
   xmlns="http://www.w3.org/2000/svg"
   xmlns:svg="http://www.w3.org/2000/svg">
  <sodipodi:namedview
     id="namedview1"
     pagecolor="#ffffff"
     inkscape:zoom="0.7"
     inkscape:current-layer="layer1" />
  <defs
     id="defs1" />
  <g
     inkscape:label="Reference"
     inkscape:groupmode="layer"
     id="layer2"
     sodipodi:insensitive="true">
    <image
       width="1024"
       height="1024"
       preserveAspectRatio="none"
       xlink:href="render.png"
       id="image1"
       x="0"
       y="0" />
  </g>
  <g
     inkscape:label="Layer 1"
     inkscape:groupmode="layer"
     id="layer1">
    <path
       style="fill:none;stroke:#ff0000;stroke-width:2"
       d="m 400,600 c 40,20 120,20 160,0"
       id="path1"
       inkscape:label="mouth" />
    <path
       style="fill:none;stroke:#0000ff;stroke-width:2"
       d="M 600,400 L 640,390 680,400"
       id="path2"><title
         id="title1">eye_r</title></path>
    <g
       id="g3"
       inkscape:label="brow_l">
      <path
         style="fill:none;stroke:#00ff00;stroke-width:2"
         d="m 560,300 40,-10 40,10"
         id="path4" />
    </g>
    <path
       style="fill:none;stroke:#0000ff;stroke-width:2"
       d="M 300,400 L 340,390 380,400"
       id="eye_l" />
    <path
       style="fill:none;stroke:#000000;stroke-width:1"
       d="M 10,10 L 20,20"
       id="path8" />
  </g>
  <g
     inkscape:groupmode="layer"
     id="layer3"
     inkscape:label="brow_r">
    <path
       style="fill:none;stroke:#00ff00;stroke-width:2"
       d="m 380,300 40,-10 40,10"
       id="path5-6" />
  </g>
</svg>
"##;

    #[test]
    fn strokes_named_as_inkscape_names_them() {
        let s = read(INKSCAPE_SVG).unwrap();
        let regions: Vec<&str> = s.iter().map(|s| s.region.as_str()).collect();
        // The unnamed stroke takes its layer's label (a job that has no
        // `Layer 1` region notes it and goes on).
        assert_eq!(regions, vec!["mouth", "eye_r", "brow_l", "eye_l", "Layer 1", "brow_r"]);
        assert_eq!(s[0].points[0], Vec2::new(400.0, 600.0));
        assert_eq!(s[5].points, vec![Vec2::new(380.0, 300.0), Vec2::new(420.0, 290.0), Vec2::new(460.0, 300.0)]);
        // data-region outranks every name; an element's own name its group's.
        let svg = INKSCAPE_SVG
            .replace("id=\"path4\"", "id=\"path4\" data-region=\"brow_r\"")
            .replace("id=\"g3\"", "id=\"g3\" data-region=\"mouth\"");
        let s = read(&svg).unwrap();
        assert_eq!(s[2].region, "brow_r");
        assert!(generated_id("path5-6") && generated_id("layer12") && generated_id("g3"));
        assert!(!generated_id("mouth") && !generated_id("eye_l") && !generated_id("path") && !generated_id("glabella2x"));
    }
}

#[cfg(test)]
mod in_place {
    use super::*;

    /// Every element of `a` but the regions' saved ones is in `b` with the
    /// same tag, attributes (namespaced ones too) and text, in order.
    fn elements(text: &str) -> Vec<(String, Vec<(String, String)>, String)> {
        let doc = usvg::roxmltree::Document::parse(text).unwrap();
        doc.descendants()
            .filter(|n| n.is_element())
            .map(|n| {
                let attrs =
                    n.attributes().map(|a| (format!("{}:{}", a.namespace().unwrap_or(""), a.name()), a.value().to_owned())).collect();
                let tag = format!("{}:{}", n.tag_name().namespace().unwrap_or(""), n.tag_name().name());
                (tag, attrs, n.text().unwrap_or("").trim().to_owned())
            })
            .collect()
    }

    #[test]
    fn an_inkscape_drawing_keeps_everything_but_the_saved_strokes() {
        // Inkscape 1.3's file, with a note in the reference layer.
        let original = super::tests::INKSCAPE_SVG.replace(
            "       y=\"0\" />\n  </g>",
            "       y=\"0\" />\n    <text\n       x=\"20\"\n       y=\"40\"\n       id=\"text1\"><tspan\n         sodipodi:role=\"line\"\n         id=\"tspan1\">smile, but less</tspan></text>\n  </g>",
        );
        assert!(original.contains("smile, but less"));
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("strokes.svg");
        std::fs::write(&path, &original).unwrap();
        let before = SvgStrokes.read(&path).unwrap();
        let stroke = |region: &str, y: f64, closed: bool| Stroke {
            region: region.into(),
            points: (0..6).map(|k| Vec2::new(380.0 + 20.0 * k as f64, y + (k as f64 - 2.5).powi(2))).collect(),
            closed,
        };
        // Five saves: the mouth twice (open, then closed), eye_l, a region
        // the file lacks, the mouth again.
        let saves = [
            stroke("mouth", 610.0, false),
            stroke("mouth", 612.0, true),
            stroke("eye_l", 400.0, false),
            stroke("jaw", 700.0, false),
            stroke("mouth", 615.0, false),
        ];
        for s in &saves {
            let old = std::fs::read(&path).unwrap();
            let new = SvgStrokes.write(&path, Some(&old), std::slice::from_ref(s), (1024, 1024)).unwrap();
            std::fs::write(&path, new).unwrap();
        }
        let text = std::fs::read_to_string(&path).unwrap();
        let after = SvgStrokes.read(&path).unwrap();
        // The saved regions read back as saved, the others as before.
        let last = |r: &str| saves.iter().rev().find(|s| s.region == r).unwrap();
        for r in ["mouth", "eye_l", "jaw"] {
            let got: Vec<&Stroke> = after.iter().filter(|s| s.region == r).collect();
            assert_eq!(got.len(), 1, "{r}");
            assert_eq!(got[0].closed, last(r).closed);
            assert!(got[0].points.iter().zip(&last(r).points).all(|(a, b)| (a - b).norm() < 1e-3), "{r}");
        }
        let others =
            |v: &[Stroke]| v.iter().filter(|s| !["mouth", "eye_l", "jaw"].contains(&s.region.as_str())).cloned().collect::<Vec<_>>();
        assert_eq!(others(&before), others(&after));
        // Element by element: the same but the saved paths' `d`, one path added.
        let (a, b) = (elements(&original), elements(&text));
        assert_eq!(b.len(), a.len() + 1);
        let changed: Vec<usize> = (0..a.len()).filter(|&k| a[k] != b[k]).collect();
        // path1 (mouth, inkscape:label) and eye_l's path, their `d` only.
        assert_eq!(changed.len(), 2, "{changed:?}");
        for &k in &changed {
            let strip = |e: &(String, Vec<(String, String)>, String)| e.1.iter().filter(|(n, _)| n != ":d").cloned().collect::<Vec<_>>();
            assert_eq!(strip(&a[k]), strip(&b[k]));
        }
        // The added stroke closes the document.
        assert!(b[a.len()].1.contains(&(":data-region".into(), "jaw".into())));
        // Namespaces, the size, the viewBox, the image and the comment are kept as bytes.
        for kept in [
            "xmlns:inkscape=\"http://www.inkscape.org/namespaces/inkscape\"",
            "xmlns:sodipodi=\"http://sodipodi.sourceforge.net/DTD/sodipodi-0.dtd\"",
            "<!-- Created with Inkscape (http://www.inkscape.org/) -->",
            "   width=\"1024\"\n   height=\"1024\"\n   viewBox=\"0 0 1024 1024\"",
            "xlink:href=\"render.png\"",
            "sodipodi:insensitive=\"true\"",
            "smile, but less",
        ] {
            assert!(text.contains(kept), "{kept}");
        }
    }
}
