//! Positions of the manifest checked against the deck of the bridge model.
//!
//! A sensor names a span, a girder and a position (x along the span, y across the deck); a
//! run drives along a lane at a lateral position; a road-profile track lies at a lateral
//! position. Each must lie on the bridge the manifest's model describes: an existing span and
//! girder, x within the span, y on the deck and within half a girder spacing of the sensor's
//! girder line, lanes and tracks on the deck. An error names the manifest field (with the
//! sensor, run, lane or track), the value and the allowed range.
//!
//! This module reads the bridge model's geometry only ([`DeckGeometry`], built from a
//! [`crate::model::bridge::Bridge`]); it knows nothing of the FE model's mechanics, and the
//! model module knows nothing of manifests.

use super::manifest::{locate_line, Manifest};
use super::quantity::LaneRef;
use super::CampaignError;
use crate::model::bridge::Bridge;

/// One span of the deck: its number, length and the lateral positions of its girder lines.
#[derive(Debug, Clone)]
pub struct DeckSpan {
    pub number: usize,
    pub length: f64,
    /// `y` of girder 1, 2, … of this span, m.
    pub girder_y: Vec<f64>,
}

/// What the manifest's positions are checked against.
#[derive(Debug, Clone)]
pub struct DeckGeometry {
    /// The model file as shown in messages.
    pub model: String,
    /// Deck width, m; the deck spans `0 ≤ y ≤ width`.
    pub width: f64,
    pub spans: Vec<DeckSpan>,
}

impl DeckGeometry {
    /// The geometry of a loaded bridge model.
    pub fn of_bridge(bridge: &Bridge, model: &str) -> DeckGeometry {
        DeckGeometry {
            model: model.to_string(),
            width: bridge.deck_width,
            spans: bridge
                .spans
                .iter()
                .map(|s| {
                    let mut g: Vec<_> = s.girders.iter().collect();
                    g.sort_by_key(|l| l.number);
                    DeckSpan {
                        number: s.number,
                        length: s.length,
                        girder_y: g.iter().map(|l| l.y).collect(),
                    }
                })
                .collect(),
        }
    }
}

/// Half the distance from girder `k` (0-based) to its nearest neighbour: how far from its
/// line a sensor of that girder may sit. A single girder owns the whole deck.
fn girder_reach(ys: &[f64], k: usize, width: f64) -> f64 {
    let mut d = f64::INFINITY;
    if k > 0 {
        d = d.min((ys[k] - ys[k - 1]).abs());
    }
    if k + 1 < ys.len() {
        d = d.min((ys[k + 1] - ys[k]).abs());
    }
    if d.is_finite() {
        d / 2.0
    } else {
        width
    }
}

/// A computed position for a message: rounded to a micrometre (no `0.9100000000000001`).
fn mm(v: f64) -> f64 {
    (v * 1e6).round() / 1e6
}

fn on_deck(y: f64, width: f64) -> bool {
    y.is_finite() && (0.0..=width).contains(&y)
}

/// Checks every position of `m` against `deck`. `origin` is the manifest as shown in
/// messages; `text` its source (to name the line of the field).
pub fn check_positions(
    m: &Manifest,
    deck: &DeckGeometry,
    origin: &str,
    text: &str,
) -> Result<(), CampaignError> {
    let bad = |field: String, message: String| CampaignError::Invalid {
        path: origin.to_string(),
        line: locate_line(text, &field),
        field,
        message,
    };
    let model = &deck.model;
    for (i, s) in m.sensors.iter().enumerate() {
        let f = |name: &str| format!("sensor[{i}] (\"{}\").{name}", s.id);
        let Some(span) = deck.spans.iter().find(|sp| sp.number == s.span as usize) else {
            return Err(bad(
                f("span"),
                format!(
                    "span {} does not exist on {model}: expected 1 to {}",
                    s.span,
                    deck.spans.len()
                ),
            ));
        };
        let ng = span.girder_y.len();
        if s.girder as usize > ng || s.girder == 0 {
            return Err(bad(
                f("girder"),
                format!(
                    "girder {} does not exist on span {} of {model}: expected 1 to {ng}",
                    s.girder, s.span
                ),
            ));
        }
        let x = s.x.0;
        if !(x.is_finite() && (0.0..=span.length).contains(&x)) {
            return Err(bad(
                f("x"),
                format!(
                    "x = {x} m lies off span {} of {model}: expected 0 to {} m from its entry support",
                    s.span, span.length
                ),
            ));
        }
        let y = s.y.0;
        if !on_deck(y, deck.width) {
            return Err(bad(
                f("y"),
                format!(
                    "y = {y} m lies off the deck of {model}: expected 0 to {} m",
                    deck.width
                ),
            ));
        }
        let k = s.girder as usize - 1;
        let (gy, reach) = (
            span.girder_y[k],
            girder_reach(&span.girder_y, k, deck.width),
        );
        if (y - gy).abs() > reach + 1e-9 {
            return Err(bad(
                f("y"),
                format!(
                    "y = {y} m is not on girder {} of {model} (its line is at y = {} m): expected {} to {} m, or the girder the sensor is on",
                    s.girder,
                    mm(gy),
                    mm((gy - reach).max(0.0)),
                    mm((gy + reach).min(deck.width))
                ),
            ));
        }
    }
    check_lateral(m, deck, &bad)
}

/// Lanes, the lanes of runs and road-profile tracks: on the deck.
fn check_lateral(
    m: &Manifest,
    deck: &DeckGeometry,
    bad: &dyn Fn(String, String) -> CampaignError,
) -> Result<(), CampaignError> {
    let (model, w) = (&deck.model, deck.width);
    let off = |what: &str, y: f64| {
        format!("{what} y = {y} m lies off the deck of {model}: expected 0 to {w} m")
    };
    for (i, l) in m.lanes.iter().enumerate() {
        if !on_deck(l.y.0, w) {
            return Err(bad(
                format!("lane[{i}] (\"{}\").y", l.name),
                off("the lane centre", l.y.0),
            ));
        }
    }
    for (i, r) in m.runs.iter().enumerate() {
        if let LaneRef::Position(y) = &r.lane {
            if !on_deck(y.0, w) {
                return Err(bad(
                    format!("run[{i}] (\"{}\").lane", r.id),
                    off("the lane centre", y.0),
                ));
            }
        }
    }
    for (i, p) in m.road_profiles.iter().enumerate() {
        for (j, t) in p.tracks.iter().enumerate() {
            if !on_deck(t.y.0, w) {
                return Err(bad(
                    format!("road_profile[{i}].track[{j}] (\"{}\").y", t.name),
                    off("the track", t.y.0),
                ));
            }
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn deck() -> DeckGeometry {
        DeckGeometry {
            model: "bridge.toml".into(),
            width: 12.8,
            spans: vec![DeckSpan {
                number: 1,
                length: 16.764,
                girder_y: vec![0.91, 2.74, 4.57],
            }],
        }
    }

    #[test]
    fn reach_is_half_the_nearest_spacing() {
        let d = deck();
        let ys = &d.spans[0].girder_y;
        assert!((girder_reach(ys, 0, 12.8) - 0.915).abs() < 1e-12);
        assert!((girder_reach(ys, 1, 12.8) - 0.915).abs() < 1e-12);
        assert_eq!(girder_reach(&[6.4], 0, 12.8), 12.8);
    }

    #[test]
    fn deck_bounds_include_edges_and_refuse_nan() {
        assert!(on_deck(0.0, 12.8) && on_deck(12.8, 12.8));
        assert!(!on_deck(-0.01, 12.8) && !on_deck(f64::NAN, 12.8) && !on_deck(13.0, 12.8));
    }
}
