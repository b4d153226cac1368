//! Writing a region's picked vertices back into the rig script that
//! defines the region (the monitor's picking), so a studio fixes a chain
//! without counting vertex ids.

use std::path::PathBuf;

use sketchface_core::{Error, Result};

/// Where `fn <name>(` is defined in `text`: the byte range of the whole
/// function, from `fn` to its closing brace.
fn function_span(text: &str, name: &str) -> Option<(usize, usize)> {
    let needle = format!("fn {name}(");
    let mut from = 0;
    while let Some(k) = text[from..].find(&needle) {
        let start = from + k;
        // At the start of a line (after indentation), not inside a comment.
        let line_start = text[..start].rfind('\n').map_or(0, |i| i + 1);
        if text[line_start..start].trim().is_empty() {
            let open = start + text[start..].find('{')?;
            let mut depth = 0usize;
            for (i, c) in text[open..].char_indices() {
                match c {
                    '{' => depth += 1,
                    '}' => {
                        depth -= 1;
                        if depth == 0 {
                            return Some((start, open + i + 1));
                        }
                    }
                    _ => {}
                }
            }
            return None;
        }
        from = start + needle.len();
    }
    None
}

/// Replaces the definition of `fn <region>()` in the first of `files` (rig
/// scripts first, then the job script) that defines it with the picks:
/// `chain([..], closed)`, or `loop_with_corners([..], [..])` when corners
/// are given, wrapped in the file's own `on_skin` / `on_face` helper when
/// it has one (so the walk stays on the skin). Written atomically; the
/// watcher then re-evaluates the job.
///
/// # Errors
/// [`Error::Invalid`] when no file defines the region or there are fewer
/// than two picks (three for a closed chain); [`Error::Io`] when the file
/// cannot be read or written.
pub fn save_region_picks(files: &[PathBuf], region: &str, picks: &[u32], closed: bool, corners: &[u32]) -> Result<PathBuf> {
    let need = if closed { 3 } else { 2 };
    if picks.len() < need {
        return Err(Error::invalid(
            format!("region `{region}`"),
            format!("{} picked vertices", picks.len()),
            format!("pick at least {need} vertices along the feature, in order"),
        ));
    }
    // Rig scripts (imports) before the job script itself.
    let mut order: Vec<&PathBuf> = files.iter().skip(1).collect();
    order.extend(files.first());
    for file in order {
        let Ok(text) = std::fs::read_to_string(file) else { continue };
        let Some((a, b)) = function_span(&text, region) else { continue };
        let list = |v: &[u32]| v.iter().map(u32::to_string).collect::<Vec<_>>().join(", ");
        let corners: Vec<u32> = corners.iter().copied().filter(|c| picks.contains(c)).collect();
        let mut body = if closed && !corners.is_empty() {
            format!("loop_with_corners([{}], [{}])", list(picks), list(&corners))
        } else {
            format!("chain([{}], {closed})", list(picks))
        };
        for helper in ["on_skin", "on_face"] {
            if function_span(&text, helper).is_some() {
                body = format!("{helper}({body})");
                break;
            }
        }
        let new = format!("{}fn {region}() {{ {body} }}{}", &text[..a], &text[b..]);
        sketchface_core::atomic::write_bytes_atomic(file, new.as_bytes())?;
        return Ok(file.clone());
    }
    Err(Error::invalid(
        format!("region `{region}`"),
        format!("no script of the job defines `fn {region}()`"),
        "define the region's chain in the rig script as a function of that name (see scripts/rigs/ict.rhai)",
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn picks_replace_the_regions_function_only() {
        let dir = tempfile::tempdir().unwrap();
        let rig = dir.path().join("rig.rhai");
        let job = dir.path().join("job.rhai");
        std::fs::write(&rig, "fn on_skin(c) { c.within = range(0, 10); c }\n// brow\nfn brow_l() {\n    landmarks(\"brow_l\")\n}\nfn mouth() { landmarks(\"mouth\") }\n")
            .unwrap();
        std::fs::write(&job, "import \"rig\" as rig;\n#{}\n").unwrap();
        let files = vec![job.clone(), rig.clone()];
        assert_eq!(save_region_picks(&files, "brow_l", &[4, 7, 9], false, &[]).unwrap(), rig);
        let text = std::fs::read_to_string(&rig).unwrap();
        assert!(
            text.contains("// brow\nfn brow_l() { on_skin(chain([4, 7, 9], false)) }\nfn mouth() { landmarks(\"mouth\") }\n"),
            "{text}"
        );
        save_region_picks(&files, "mouth", &[1, 2, 3, 5], true, &[2, 8]).unwrap();
        let text = std::fs::read_to_string(&rig).unwrap();
        assert!(text.contains("fn mouth() { on_skin(loop_with_corners([1, 2, 3, 5], [2])) }"), "{text}");
        let e = save_region_picks(&files, "eye_l", &[1, 2, 3], true, &[]).unwrap_err().to_string();
        assert!(e.contains("defines `fn eye_l()`"), "{e}");
        let e = save_region_picks(&files, "mouth", &[1, 2], true, &[]).unwrap_err().to_string();
        assert!(e.contains("at least 3"), "{e}");
    }
}
