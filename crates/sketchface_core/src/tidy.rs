//! Strokes as hands draw them: a region drawn in several strokes, a closed
//! outline that overshoots its start or stops short of it, a hook where the
//! pen landed or lifted. Each decision is reported in words.

use crate::Vec2;
use crate::sketch::{Stroke, polyline_length};

/// Joins a region's strokes into one, in drawing order: each next stroke is
/// the one whose nearer end is closest to the line so far, turned round if
/// its far end is nearer. One stroke comes back as it is.
pub fn join_strokes(mut strokes: Vec<Stroke>) -> (Option<Stroke>, Vec<String>) {
    // A stroke without points has no ends to join: left for the stroke
    // checks to report (when it is the only one) or dropped.
    if strokes.len() > 1 && strokes.iter().any(|s| s.points.is_empty()) {
        let kept: Vec<Stroke> = strokes.iter().filter(|s| !s.points.is_empty()).cloned().collect();
        if !kept.is_empty() {
            strokes = kept;
        } else {
            strokes.truncate(1);
        }
    }
    if strokes.len() <= 1 {
        return (strokes.pop(), Vec::new());
    }
    let n = strokes.len();
    let mut line = strokes.remove(0);
    line.closed = false;
    let mut gaps = Vec::new();
    while !strokes.is_empty() {
        let end = line.points[line.points.len() - 1];
        let (k, flip, gap) = strokes
            .iter()
            .enumerate()
            .flat_map(|(k, s)| [(k, false, (s.points[0] - end).norm()), (k, true, (s.points[s.points.len() - 1] - end).norm())])
            .min_by(|a, b| a.2.total_cmp(&b.2))
            .unwrap_or((0, false, 0.0));
        let mut next = strokes.remove(k);
        if flip {
            next.points.reverse();
        }
        gaps.push(gap);
        line.points.extend(next.points);
    }
    let note = format!("joined {n} strokes end to end (gaps {} px)", gaps.iter().map(|g| format!("{g:.1}")).collect::<Vec<_>>().join(", "));
    (Some(line), vec![note])
}

fn cut_hook(points: &mut Vec<Vec2>, length: f64) -> Option<f64> {
    // The way the stroke was going before its last fifth (from 35 % to 20 %
    // from the end); its tip is the farthest point that way in the last
    // fifth. An end that comes back from the tip by more than 0.3 of its
    // distance (a turn past about 107 degrees) is a hook: cut at the tip.
    let n = points.len();
    if n < 6 {
        return None;
    }
    let (cum, total) = crate::sketch::arc_lengths(points, false);
    let at = |from_end: f64| (0..n).rev().find(|&i| total - cum[i] >= from_end * length).unwrap_or(0);
    let (a, b) = (at(0.35), at(0.20));
    let dir = points[b] - points[a];
    if a >= b || dir.norm() == 0.0 {
        return None;
    }
    let dir = dir.normalize();
    let tip = (b..n).max_by(|&i, &j| (points[i] - points[a]).dot(&dir).total_cmp(&(points[j] - points[a]).dot(&dir)))?;
    if tip + 1 >= n {
        return None;
    }
    let back = points[n - 1] - points[tip];
    if back.dot(&dir) > -0.3 * back.norm() {
        return None;
    }
    let cut = polyline_length(&points[tip..], false);
    points.truncate(tip + 1);
    Some(cut)
}

/// The stroke as the region's chain needs it: for an open chain, hooks at
/// the ends dropped; for a closed chain, an open outline that passes its start again trimmed
/// there (overshoot), and one that stops within a quarter of its length of
/// its start closed (gap). Returns the stroke and what was done.
pub fn tidy_for_chain(stroke: &Stroke, chain_closed: bool) -> (Stroke, Vec<String>) {
    let mut s = stroke.clone();
    let mut notes = Vec::new();
    let length = polyline_length(&s.points, s.closed);
    if length <= 0.0 || s.points.len() < 4 {
        return (s, notes);
    }
    // Hooks on open chains (brows); an outline curls round by nature, and
    // its ends are dealt with below.
    if !s.closed && !chain_closed {
        for end in ["end", "start"] {
            if end == "start" {
                s.points.reverse();
            }
            if let Some(cut) = cut_hook(&mut s.points, length) {
                notes.push(format!("ignored a hook of {cut:.1} px at the stroke's {end}"));
            }
            if end == "start" {
                s.points.reverse();
            }
        }
    }
    if chain_closed && !s.closed {
        let length = polyline_length(&s.points, false);
        let p0 = s.points[0];
        let tol = (0.04 * length).max(2.0);
        // Past 60 % of the way round, the point nearest the start.
        let (cum, _) = crate::sketch::arc_lengths(&s.points, false);
        let late = (0..s.points.len()).filter(|&i| cum[i] > 0.6 * length);
        if let Some(k) = late.min_by(|&i, &j| (s.points[i] - p0).norm().total_cmp(&(s.points[j] - p0).norm())) {
            let gap = (s.points[k] - p0).norm();
            if gap <= tol && k + 1 < s.points.len() {
                let over = polyline_length(&s.points[k..], false);
                s.points.truncate(k + 1);
                s.closed = true;
                notes.push(format!("trimmed an overshoot of {:.0} % past the start", 100.0 * over / length));
            }
        }
        if !s.closed {
            let gap = (s.points[s.points.len() - 1] - p0).norm();
            if gap <= 0.25 * length {
                s.closed = true;
                notes.push(format!("closed a gap of {gap:.1} px ({:.0} % of the outline)", 100.0 * gap / length));
            }
        }
    }
    (s, notes)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn circle(from: f64, to: f64, n: usize) -> Vec<Vec2> {
        (0..=n)
            .map(|k| {
                let t = from + (to - from) * k as f64 / n as f64;
                Vec2::new(100.0 + 50.0 * t.cos(), 100.0 + 30.0 * t.sin())
            })
            .collect()
    }

    fn stroke(points: Vec<Vec2>) -> Stroke {
        Stroke { region: "mouth".into(), points, closed: false }
    }

    #[test]
    fn outlines_as_drawn_are_closed_and_trimmed() {
        let tau = std::f64::consts::TAU;
        // 15 % overshoot: trimmed back to the start.
        let (s, notes) = tidy_for_chain(&stroke(circle(0.0, 1.15 * tau, 115)), true);
        assert!(s.closed, "{notes:?}");
        assert!((polyline_length(&s.points, false) / polyline_length(&circle(0.0, tau, 100), false) - 1.0).abs() < 0.03);
        // 0.15 of 1.15 turns of an ellipse: 12 % of what was drawn.
        assert!(notes[0].contains("trimmed an overshoot of 12 %"), "{notes:?}");
        // The last 10 % missing: closed.
        let (s, notes) = tidy_for_chain(&stroke(circle(0.0, 0.9 * tau, 90)), true);
        assert!(s.closed && notes[0].contains("closed a gap"), "{notes:?}");
        // An open chain keeps an open stroke open.
        let (s, _) = tidy_for_chain(&stroke(circle(0.0, 0.9 * tau, 90)), false);
        assert!(!s.closed);
        // Half the outline is not "a small gap".
        let (s, _) = tidy_for_chain(&stroke(circle(0.0, 0.5 * tau, 50)), true);
        assert!(!s.closed);
    }

    #[test]
    fn hooks_at_the_ends_are_dropped() {
        let mut pts: Vec<Vec2> = (0..=40).map(|k| Vec2::new(k as f64 * 5.0, 0.0)).collect();
        // The pen lifted with a flick back and down.
        pts.extend((1..=4).map(|k| Vec2::new(200.0 - k as f64 * 3.0, k as f64 * 2.0)));
        let (s, notes) = tidy_for_chain(&stroke(pts.clone()), false);
        assert_eq!(s.points.last().copied(), Some(Vec2::new(200.0, 0.0)), "{notes:?}");
        assert!(notes[0].contains("hook") && notes[0].contains("end"), "{notes:?}");
        // At the start too.
        let mut rev = pts;
        rev.reverse();
        let (s, notes) = tidy_for_chain(&stroke(rev), false);
        assert_eq!(s.points.first().copied(), Some(Vec2::new(200.0, 0.0)), "{notes:?}");
        assert!(notes[0].contains("hook") && notes[0].contains("start"), "{notes:?}");
        // A straight stroke is left alone.
        let straight: Vec<Vec2> = (0..=40).map(|k| Vec2::new(k as f64 * 5.0, 0.0)).collect();
        let (s, notes) = tidy_for_chain(&stroke(straight.clone()), false);
        assert!(notes.is_empty() && s.points == straight);
    }

    #[test]
    fn strokes_of_a_region_join_in_order() {
        let upper = stroke(circle(0.0, std::f64::consts::PI, 30));
        // The lower lip drawn from the wrong end.
        let mut lower_pts = circle(std::f64::consts::PI, std::f64::consts::TAU, 30);
        lower_pts.reverse();
        let (s, notes) = join_strokes(vec![upper, stroke(lower_pts)]);
        let s = s.unwrap();
        assert_eq!(s.points.len(), 62);
        assert!(notes[0].contains("joined 2 strokes"), "{notes:?}");
        // In order all the way round: the x of the start (150) then the far side (50) then back.
        assert!((s.points[0].x - 150.0).abs() < 1e-9 && (s.points[30].x - 50.0).abs() < 1e-9 && (s.points[61].x - 150.0).abs() < 1e-9);
        // Empty strokes among them do not bring it down.
        let (s, _) = join_strokes(vec![stroke(vec![]), stroke(circle(0.0, 1.0, 5)), stroke(vec![])]);
        assert_eq!(s.unwrap().points.len(), 6);
        let (s, _) = join_strokes(vec![stroke(vec![]), stroke(vec![])]);
        assert!(s.unwrap().points.is_empty());
    }
}
