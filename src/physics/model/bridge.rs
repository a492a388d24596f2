//! Bridge descriptions (TOML) and the grillage generator that turns them into an FE model.
//!
//! A description gives one or more simple spans in a row, the girders, the deck and the
//! diaphragms; the generator lays out longitudinal girder members and transverse deck or
//! diaphragm members on a regular mesh (Hambly's grillage analogy) with simple supports.
//! An explicit FE model (the JSON layout of `model export`) can be used instead, with the
//! girder lines named so that wheels can find the deck. The result, [`Bridge`], carries the
//! FE model plus the geometry that contact and response recovery need (span layout, girder
//! lines, lanes, section depths). Nothing here knows about vehicles or time stepping.

use crate::model::fe::{Element, FeExport, FeModel, MassForm, Node, Section, Support};
use serde::Deserialize;
use std::path::{Path, PathBuf};

pub const GRAVITY: f64 = 9.81;

#[derive(Debug, thiserror::Error)]
pub enum BridgeError {
    #[error("{file}: cannot read: {source}")]
    Io {
        file: PathBuf,
        source: std::io::Error,
    },
    #[error("{file}: {message}")]
    Parse { file: PathBuf, message: String },
    #[error("{file}: field `{field}`: {message}")]
    Field {
        file: PathBuf,
        field: String,
        message: String,
    },
}

/// Section properties as written in a bridge file.
#[derive(Clone, Debug, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct SectionSpec {
    #[serde(rename = "E")]
    pub e: Option<f64>,
    #[serde(rename = "G")]
    pub g: Option<f64>,
    pub poisson: Option<f64>,
    #[serde(rename = "A")]
    pub a: Option<f64>,
    #[serde(rename = "Iy")]
    pub iy: Option<f64>,
    #[serde(rename = "Iz")]
    pub iz: Option<f64>,
    #[serde(rename = "J")]
    pub j: Option<f64>,
    /// Weight per length in N/m, as the paper's Table 1 gives it.
    pub weight_per_length: Option<f64>,
    /// Mass per length in kg/m (alternative to `weight_per_length`).
    pub mass_per_length: Option<f64>,
    /// Overall depth (m), for strain recovery.
    pub depth: Option<f64>,
    /// Height of the neutral axis above the bottom fibre (m); default half the depth.
    pub neutral_axis_height: Option<f64>,
}

impl SectionSpec {
    /// `self` with the fields of `over` that are set (how `[exterior_girder]` inherits).
    pub fn overlay(&self, over: &SectionSpec) -> SectionSpec {
        SectionSpec {
            e: over.e.or(self.e),
            g: over
                .g
                .or(if over.poisson.is_some() { None } else { self.g }),
            poisson: over
                .poisson
                .or(if over.g.is_some() { None } else { self.poisson }),
            a: over.a.or(self.a),
            iy: over.iy.or(self.iy),
            iz: over.iz.or(self.iz),
            j: over.j.or(self.j),
            weight_per_length: over
                .weight_per_length
                .or(if over.mass_per_length.is_some() {
                    None
                } else {
                    self.weight_per_length
                }),
            mass_per_length: over
                .mass_per_length
                .or(if over.weight_per_length.is_some() {
                    None
                } else {
                    self.mass_per_length
                }),
            depth: over.depth.or(self.depth),
            neutral_axis_height: over.neutral_axis_height.or(self.neutral_axis_height),
        }
    }
}

/// The deck as a plate, from which the transverse strips are derived.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DeckSpec {
    pub thickness: f64,
    #[serde(rename = "E")]
    pub e: f64,
    #[serde(default = "default_poisson")]
    pub poisson: f64,
    /// kg/m³; 0 when the deck's mass is already counted in the girders.
    #[serde(default)]
    pub density: f64,
}

fn default_poisson() -> f64 {
    0.2
}

#[derive(Clone, Debug, Deserialize)]
#[serde(untagged)]
pub enum Stations {
    Named(String),
    Fractions(Vec<f64>),
}

#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DiaphragmSpec {
    /// "ends", "ends-and-midspan", "ends-and-thirds", "none", or a list of fractions of the
    /// span (0 = entry support, 1 = exit support).
    pub stations: Stations,
}

#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DampingSpec {
    /// Damping ratio at the two reference frequencies.
    #[serde(default = "default_ratio")]
    pub ratio: f64,
    /// Reference frequencies: the first two vertical bending modes unless given (Hz).
    pub frequencies_hz: Option<[f64; 2]>,
}

fn default_ratio() -> f64 {
    0.02
}

impl Default for DampingSpec {
    fn default() -> Self {
        DampingSpec {
            ratio: 0.02,
            frequencies_hz: None,
        }
    }
}

#[derive(Clone, Debug, Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields)]
pub struct Lane {
    pub name: String,
    /// Lateral position of the lane centre from the deck's left edge (y = 0), m.
    pub center: f64,
}

#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ExplicitSpec {
    /// Path (relative to the bridge file) of an FE model in the `bridgebounds.fe-model` JSON layout.
    pub fe_model: String,
    /// Node ids of each longitudinal girder line, ordered along x; lines ordered along y.
    pub girder_lines: Vec<Vec<usize>>,
    /// Neutral-axis height above the bottom fibre of each girder line (m), for strain.
    #[serde(default)]
    pub neutral_axis_heights: Vec<f64>,
}

/// A bridge file.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BridgeSpec {
    pub name: String,
    #[serde(default)]
    pub description: Option<String>,
    /// Lengths of the simple spans in a row (m).
    #[serde(default)]
    pub span_lengths: Vec<f64>,
    /// Length of road before the first span (m).
    #[serde(default = "default_approach")]
    pub approach_length: f64,
    #[serde(default)]
    pub girders: usize,
    #[serde(default)]
    pub girder_spacing: f64,
    #[serde(default)]
    pub elements_per_girder: usize,
    pub deck_width: f64,
    #[serde(default)]
    pub mass: MassForm,
    #[serde(default)]
    pub lanes: Vec<Lane>,
    pub girder: Option<SectionSpec>,
    pub exterior_girder: Option<SectionSpec>,
    pub deck: Option<DeckSpec>,
    pub diaphragm: Option<SectionSpec>,
    pub end_diaphragm: Option<SectionSpec>,
    pub diaphragms: Option<DiaphragmSpec>,
    #[serde(default)]
    pub damping: DampingSpec,
    pub explicit: Option<ExplicitSpec>,
}

fn default_approach() -> f64 {
    30.0
}

/// One longitudinal line of girder nodes on one span.
#[derive(Clone, Debug)]
pub struct GirderLine {
    /// Girder number counted from the deck's left edge, from 1.
    pub number: usize,
    pub y: f64,
    /// Node ids ordered along x.
    pub nodes: Vec<usize>,
    /// Height of the neutral axis above the bottom fibre (m).
    pub neutral_axis_height: f64,
}

/// A simple span of the bridge.
#[derive(Clone, Debug)]
pub struct Span {
    pub number: usize,
    pub x_start: f64,
    pub length: f64,
    pub girders: Vec<GirderLine>,
}

impl Span {
    pub fn x_end(&self) -> f64 {
        self.x_start + self.length
    }
}

/// A bridge ready for analysis: the FE model and the geometry around it.
#[derive(Clone, Debug)]
pub struct Bridge {
    pub name: String,
    pub fe: FeModel,
    pub spans: Vec<Span>,
    pub approach_length: f64,
    pub deck_width: f64,
    pub lanes: Vec<Lane>,
    pub damping: DampingSpec,
    /// The description this bridge was generated from (None for explicit models).
    pub spec: Option<BridgeSpec>,
}

impl Bridge {
    pub fn length(&self) -> f64 {
        self.spans.last().map(|s| s.x_end()).unwrap_or(0.0)
    }

    pub fn lane(&self, name_or_number: &str) -> Option<&Lane> {
        if let Ok(k) = name_or_number.parse::<usize>() {
            if k >= 1 && k <= self.lanes.len() {
                return Some(&self.lanes[k - 1]);
            }
        }
        self.lanes.iter().find(|l| l.name == name_or_number)
    }

    pub fn span_at(&self, x: f64) -> Option<&Span> {
        self.spans.iter().find(|s| x >= s.x_start && x <= s.x_end())
    }

    /// Loads a bridge file (TOML).
    pub fn from_file(path: &Path) -> Result<Bridge, BridgeError> {
        let text = crate::input::read_text(path).map_err(|source| BridgeError::Io {
            file: path.to_path_buf(),
            source,
        })?;
        let spec: BridgeSpec = toml::from_str(&text).map_err(|e| BridgeError::Parse {
            file: path.to_path_buf(),
            message: describe_toml_error(&text, &e),
        })?;
        Bridge::from_spec(spec, path)
    }

    pub fn from_spec(spec: BridgeSpec, path: &Path) -> Result<Bridge, BridgeError> {
        let ferr = |field: &str, message: String| BridgeError::Field {
            file: path.to_path_buf(),
            field: field.to_string(),
            message,
        };
        positive(path, "deck_width", spec.deck_width)?;
        non_negative(path, "approach_length", spec.approach_length)?;
        if !(0.0..0.5).contains(&spec.damping.ratio) {
            return Err(ferr(
                "damping.ratio",
                format!("expected a ratio in [0, 0.5), found {}", spec.damping.ratio),
            ));
        }
        if let Some(f) = spec.damping.frequencies_hz {
            if !(f[0] > 0.0 && f[1] > f[0]) {
                return Err(ferr(
                    "damping.frequencies_hz",
                    format!("expected two increasing positive frequencies, found {f:?}"),
                ));
            }
        }
        for (i, lane) in spec.lanes.iter().enumerate() {
            if !(lane.center > 0.0 && lane.center < spec.deck_width) {
                return Err(ferr(
                    &format!("lanes[{i}].center"),
                    format!(
                        "lane `{}` centre at y = {} m lies outside the deck (0 to {} m)",
                        lane.name, lane.center, spec.deck_width
                    ),
                ));
            }
        }
        let bridge = if let Some(ex) = &spec.explicit {
            explicit_bridge(&spec, ex, path)?
        } else {
            generate_grillage(&spec, path)?
        };
        bridge
            .fe
            .validate()
            .map_err(|e| ferr("model", e.to_string()))?;
        Ok(bridge)
    }
}

/// Turns a toml error into "line L, column C: message".
pub fn describe_toml_error(text: &str, e: &toml::de::Error) -> String {
    match e.span() {
        Some(span) => {
            let before = &text[..span.start.min(text.len())];
            let line = before.matches('\n').count() + 1;
            let col = before.len() - before.rfind('\n').map(|p| p + 1).unwrap_or(0) + 1;
            format!("line {line}, column {col}: {}", e.message())
        }
        None => e.message().to_string(),
    }
}

fn positive(path: &Path, field: &str, v: f64) -> Result<(), BridgeError> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(BridgeError::Field {
            file: path.to_path_buf(),
            field: field.into(),
            message: format!("expected a positive number, found {v}"),
        })
    }
}

fn non_negative(path: &Path, field: &str, v: f64) -> Result<(), BridgeError> {
    if v.is_finite() && v >= 0.0 {
        Ok(())
    } else {
        Err(BridgeError::Field {
            file: path.to_path_buf(),
            field: field.into(),
            message: format!("expected a non-negative number, found {v}"),
        })
    }
}

/// A section plus what strain recovery needs.
struct ResolvedSection {
    section: Section,
    neutral_axis_height: f64,
}

fn resolve_section(
    path: &Path,
    name: &str,
    s: &SectionSpec,
) -> Result<ResolvedSection, BridgeError> {
    let need = |field: &str, v: Option<f64>| -> Result<f64, BridgeError> {
        let full = format!("{name}.{field}");
        match v {
            Some(v) => {
                positive(path, &full, v)?;
                Ok(v)
            }
            None => Err(BridgeError::Field {
                file: path.to_path_buf(),
                field: full,
                message: "missing; expected a positive number".into(),
            }),
        }
    };
    let e = need("E", s.e)?;
    let g = shear_modulus(path, name, s, e)?;
    let a = need("A", s.a)?;
    let iy = need("Iy", s.iy)?;
    let iz = need("Iz", s.iz)?;
    let j = need("J", s.j)?;
    let m = mass_per_length(path, name, s)?;
    let na = neutral_axis_height(path, name, s, a, iy)?;
    Ok(ResolvedSection {
        section: Section {
            e,
            g,
            a,
            iy,
            iz,
            j,
            mass_per_length: m,
            // The torsional inertia of the member, ρ·Ip = m·(Iy + Iz)/A.
            polar_mass_per_length: m * (iy + iz) / a,
        },
        neutral_axis_height: na,
    })
}

/// G as given, or from Poisson's ratio, or for concrete (ν = 0.2) when neither is given.
fn shear_modulus(path: &Path, name: &str, s: &SectionSpec, e: f64) -> Result<f64, BridgeError> {
    match (s.g, s.poisson) {
        (Some(g), None) => {
            positive(path, &format!("{name}.G"), g)?;
            Ok(g)
        }
        (None, Some(nu)) => {
            if !(nu > -1.0 && nu < 0.5) {
                return Err(BridgeError::Field {
                    file: path.to_path_buf(),
                    field: format!("{name}.poisson"),
                    message: format!("expected Poisson's ratio in (-1, 0.5), found {nu}"),
                });
            }
            Ok(e / (2.0 * (1.0 + nu)))
        }
        (None, None) => Ok(e / 2.4), // ν = 0.2, concrete
        (Some(_), Some(_)) => Err(BridgeError::Field {
            file: path.to_path_buf(),
            field: format!("{name}.G"),
            message: "give either G or poisson, not both".into(),
        }),
    }
}

/// Mass per metre from exactly one of weight_per_length (N/m) and mass_per_length (kg/m).
fn mass_per_length(path: &Path, name: &str, s: &SectionSpec) -> Result<f64, BridgeError> {
    match (s.weight_per_length, s.mass_per_length) {
        (Some(w), None) => {
            non_negative(path, &format!("{name}.weight_per_length"), w)?;
            Ok(w / GRAVITY)
        }
        (None, Some(m)) => {
            non_negative(path, &format!("{name}.mass_per_length"), m)?;
            Ok(m)
        }
        (None, None) => Err(BridgeError::Field {
            file: path.to_path_buf(),
            field: format!("{name}.weight_per_length"),
            message: "missing; give weight_per_length (N/m) or mass_per_length (kg/m)".into(),
        }),
        (Some(_), Some(_)) => Err(BridgeError::Field {
            file: path.to_path_buf(),
            field: format!("{name}.mass_per_length"),
            message: "give either weight_per_length or mass_per_length, not both".into(),
        }),
    }
}

/// The neutral axis above the soffit, for strain recovery: as given, half the depth, or the
/// half-height of the rectangle of the same A and Iy.
fn neutral_axis_height(
    path: &Path,
    name: &str,
    s: &SectionSpec,
    a: f64,
    iy: f64,
) -> Result<f64, BridgeError> {
    if let Some(d) = s.depth {
        positive(path, &format!("{name}.depth"), d)?;
    }
    match (s.neutral_axis_height, s.depth) {
        (Some(h), _) => {
            positive(path, &format!("{name}.neutral_axis_height"), h)?;
            Ok(h)
        }
        (None, Some(d)) => Ok(d / 2.0),
        (None, None) => Ok((12.0 * iy / a).sqrt() * 0.5 * 3f64.sqrt()),
    }
}

fn deck_strip(deck: &DeckSpec, width: f64) -> Section {
    let t = deck.thickness;
    let m = deck.density * width * t;
    Section {
        e: deck.e,
        g: deck.e / (2.0 * (1.0 + deck.poisson)),
        a: width * t,
        iy: width * t.powi(3) / 12.0,
        iz: t * width.powi(3) / 12.0,
        // Hambly: the grillage torsion constant of a slab strip is b t³/6.
        j: width * t.powi(3) / 6.0,
        mass_per_length: m,
        polar_mass_per_length: m * (width * width + t * t) / 12.0,
    }
}

/// Most spans, girders and elements per girder of a generated grillage, and most nodes in
/// all: beyond them the model takes hours to assemble or exhausts memory (20 girders × 144
/// elements, 8,620 DOFs, set up in 6 s).
pub const MAX_SPANS: usize = 50;
pub const MAX_GIRDERS: usize = 50;
pub const MAX_ELEMENTS_PER_GIRDER: usize = 1000;
pub const MAX_NODES: usize = 20_000;

fn check_model_size(spec: &BridgeSpec, path: &Path) -> Result<(), BridgeError> {
    let ferr = |field: &str, message: String| BridgeError::Field {
        file: path.to_path_buf(),
        field: field.to_string(),
        message,
    };
    let spans = spec.span_lengths.len();
    if spans > MAX_SPANS {
        return Err(ferr(
            "span_lengths",
            format!("{spans} spans; at most {MAX_SPANS} are accepted"),
        ));
    }
    if spec.girders > MAX_GIRDERS {
        return Err(ferr(
            "girders",
            format!("expected at most {MAX_GIRDERS}, found {}", spec.girders),
        ));
    }
    if spec.elements_per_girder > MAX_ELEMENTS_PER_GIRDER {
        return Err(ferr(
            "elements_per_girder",
            format!(
                "expected at most {MAX_ELEMENTS_PER_GIRDER}, found {}",
                spec.elements_per_girder
            ),
        ));
    }
    let nodes = spans * spec.girders * (spec.elements_per_girder + 1);
    if nodes > MAX_NODES {
        return Err(ferr(
            "elements_per_girder",
            format!(
                "{spans} spans × {} girders × {} elements make {nodes} nodes; at most {MAX_NODES} are accepted",
                spec.girders, spec.elements_per_girder
            ),
        ));
    }
    for (i, &l) in spec.span_lengths.iter().enumerate() {
        if l > 1000.0 {
            return Err(ferr(
                &format!("span_lengths[{i}]"),
                format!("expected at most 1000 m, found {l}"),
            ));
        }
    }
    if !(spec.approach_length.is_finite() && (0.0..=10_000.0).contains(&spec.approach_length)) {
        return Err(ferr(
            "approach_length",
            format!("expected 0 to 10000 m, found {}", spec.approach_length),
        ));
    }
    if !(spec.deck_width.is_finite() && spec.deck_width > 0.0 && spec.deck_width <= 200.0) {
        return Err(ferr(
            "deck_width",
            format!(
                "expected more than 0 and at most 200 m, found {}",
                spec.deck_width
            ),
        ));
    }
    Ok(())
}

fn generate_grillage(spec: &BridgeSpec, path: &Path) -> Result<Bridge, BridgeError> {
    check_grid(spec, path)?;
    let sections = GrillageSections::resolve(spec, path)?;
    let stations = diaphragm_stations(spec, path)?;
    let ng = spec.girders;
    let y0 = if ng > 1 {
        (spec.deck_width - spec.girder_spacing * (ng - 1) as f64) / 2.0
    } else {
        spec.deck_width / 2.0
    };
    let mut grid = Grid {
        spec,
        path,
        sections: &sections,
        stations: &stations,
        y0,
        nodes: Vec::new(),
        elements: Vec::new(),
        supports: Vec::new(),
        spans: Vec::new(),
    };
    let mut x_start = 0.0;
    for (si, &length) in spec.span_lengths.iter().enumerate() {
        grid.add_span(si, x_start, length)?;
        x_start += length;
    }
    Ok(Bridge {
        name: spec.name.clone(),
        fe: FeModel {
            nodes: grid.nodes,
            elements: grid.elements,
            supports: grid.supports,
            mass_form: spec.mass,
        },
        spans: grid.spans,
        approach_length: spec.approach_length,
        deck_width: spec.deck_width,
        lanes: spec.lanes.clone(),
        damping: spec.damping.clone(),
        spec: Some(spec.clone()),
    })
}

fn grid_err(path: &Path, field: &str, message: String) -> BridgeError {
    BridgeError::Field {
        file: path.to_path_buf(),
        field: field.to_string(),
        message,
    }
}

/// The grid's counts and sizes: spans, girders, elements per girder, the girders' spread
/// inside the deck, the model's size.
fn check_grid(spec: &BridgeSpec, path: &Path) -> Result<(), BridgeError> {
    let ferr = |field: &str, message: String| grid_err(path, field, message);
    if spec.span_lengths.is_empty() {
        return Err(ferr(
            "span_lengths",
            "expected at least one span length (m), e.g. span_lengths = [12.19]".into(),
        ));
    }
    for (i, &l) in spec.span_lengths.iter().enumerate() {
        positive(path, &format!("span_lengths[{i}]"), l)?;
    }
    if spec.girders == 0 {
        return Err(ferr("girders", "expected at least 1 girder".into()));
    }
    if spec.elements_per_girder < 2 {
        return Err(ferr(
            "elements_per_girder",
            format!("expected at least 2, found {}", spec.elements_per_girder),
        ));
    }
    check_model_size(spec, path)?;
    if spec.girders > 1 {
        positive(path, "girder_spacing", spec.girder_spacing)?;
        let total = spec.girder_spacing * (spec.girders - 1) as f64;
        if total >= spec.deck_width {
            return Err(ferr(
                "girder_spacing",
                format!(
                    "{} girders at {} m span {total} m, wider than the deck ({} m)",
                    spec.girders, spec.girder_spacing, spec.deck_width
                ),
            ));
        }
    }
    Ok(())
}

/// The span fractions of the diaphragm lines.
fn diaphragm_stations(spec: &BridgeSpec, path: &Path) -> Result<Vec<f64>, BridgeError> {
    let ferr = |field: &str, message: String| grid_err(path, field, message);
    Ok(match spec.diaphragms.as_ref().map(|d| &d.stations) {
        None => vec![0.0, 1.0],
        Some(Stations::Named(n)) => match n.as_str() {
            "none" => vec![],
            "ends" => vec![0.0, 1.0],
            "ends-and-midspan" => vec![0.0, 0.5, 1.0],
            "ends-and-thirds" => vec![0.0, 1.0 / 3.0, 2.0 / 3.0, 1.0],
            other => {
                return Err(ferr(
                    "diaphragms.stations",
                    format!("unknown `{other}`; expected \"none\", \"ends\", \"ends-and-midspan\", \"ends-and-thirds\" or a list of span fractions"),
                ))
            }
        },
        Some(Stations::Fractions(v)) => {
            for (i, f) in v.iter().enumerate() {
                if !(0.0..=1.0).contains(f) {
                    return Err(ferr(
                        &format!("diaphragms.stations[{i}]"),
                        format!("expected a fraction of the span in [0, 1], found {f}"),
                    ));
                }
            }
            v.clone()
        }
    })
}

/// The sections of a generated grillage: girders (interior, exterior) and, with more than one
/// girder, the transverse members (diaphragms, end diaphragms, deck strips).
struct GrillageSections {
    interior: ResolvedSection,
    exterior: ResolvedSection,
    diaphragm: Option<ResolvedSection>,
    end_diaphragm: Option<ResolvedSection>,
    deck: Option<DeckSpec>,
}

impl GrillageSections {
    fn resolve(spec: &BridgeSpec, path: &Path) -> Result<Self, BridgeError> {
        let girder_spec = spec
            .girder
            .as_ref()
            .ok_or_else(|| grid_err(path, "girder", "missing the [girder] section".into()))?;
        let interior = resolve_section(path, "girder", girder_spec)?;
        let exterior = match &spec.exterior_girder {
            Some(over) => resolve_section(path, "exterior_girder", &girder_spec.overlay(over))?,
            None => resolve_section(path, "girder", girder_spec)?,
        };
        let mut out = GrillageSections {
            interior,
            exterior,
            diaphragm: None,
            end_diaphragm: None,
            deck: None,
        };
        if spec.girders > 1 {
            out.diaphragm = spec
                .diaphragm
                .as_ref()
                .map(|d| resolve_section(path, "diaphragm", d))
                .transpose()?;
            out.end_diaphragm = match &spec.end_diaphragm {
                Some(e) => Some(resolve_section(path, "end_diaphragm", e)?),
                None => None,
            };
            out.deck = spec.deck.clone();
            if let Some(dk) = &out.deck {
                positive(path, "deck.thickness", dk.thickness)?;
                positive(path, "deck.E", dk.e)?;
                non_negative(path, "deck.density", dk.density)?;
            }
        }
        Ok(out)
    }
}

/// The grillage being generated, span by span.
struct Grid<'a> {
    spec: &'a BridgeSpec,
    path: &'a Path,
    sections: &'a GrillageSections,
    stations: &'a [f64],
    /// y of the first girder (m from the deck's left edge).
    y0: f64,
    nodes: Vec<Node>,
    elements: Vec<Element>,
    supports: Vec<Support>,
    spans: Vec<Span>,
}

impl Grid<'_> {
    /// Nodes, girder elements, supports and transverse members of span `si`.
    fn add_span(&mut self, si: usize, x_start: f64, length: f64) -> Result<(), BridgeError> {
        let (ne, ng, s) = (
            self.spec.elements_per_girder,
            self.spec.girders,
            self.spec.girder_spacing,
        );
        let base = self.nodes.len();
        let dx = length / ne as f64;
        for line in 0..=ne {
            for g in 0..ng {
                let id = self.nodes.len();
                self.nodes.push(Node {
                    id,
                    xyz: [x_start + line as f64 * dx, self.y0 + g as f64 * s, 0.0],
                });
            }
        }
        let prefix = if self.spec.span_lengths.len() > 1 {
            format!("span-{}/", si + 1)
        } else {
            String::new()
        };
        let girders = (0..ng).map(|g| self.add_girder(base, g, &prefix)).collect();
        if ng > 1 {
            for line in 0..=ne {
                self.add_transverse_line(base, line, dx, &prefix)?;
            }
        }
        self.spans.push(Span {
            number: si + 1,
            x_start,
            length,
            girders,
        });
        Ok(())
    }

    /// The FE node of grid line `line` (along x) and girder `g` of the span whose first node
    /// is `base`.
    fn node(&self, base: usize, line: usize, g: usize) -> usize {
        base + line * self.spec.girders + g
    }

    /// The elements and supports of girder `g` of a span.
    fn add_girder(&mut self, base: usize, g: usize, prefix: &str) -> GirderLine {
        let (ne, ng) = (self.spec.elements_per_girder, self.spec.girders);
        let edge = g == 0 || g == ng - 1;
        let sec = if edge {
            &self.sections.exterior
        } else {
            &self.sections.interior
        };
        let source = if edge && self.spec.exterior_girder.is_some() {
            "exterior_girder"
        } else {
            "girder"
        };
        for line in 0..ne {
            self.elements.push(Element {
                id: self.elements.len(),
                nodes: [self.node(base, line, g), self.node(base, line + 1, g)],
                group: format!("{prefix}girder-{}", g + 1),
                section: sec.section.clone(),
                vecxz: [0.0, 0.0, 1.0],
                source: source.into(),
            });
        }
        // Simple supports: pinned at the entry, roller along x at the exit; torsion
        // restrained at both (diaphragm-braced bearings).
        self.supports.push(Support {
            node: self.node(base, 0, g),
            fixed: [true, true, true, true, false, false],
        });
        self.supports.push(Support {
            node: self.node(base, ne, g),
            fixed: [false, true, true, true, false, false],
        });
        GirderLine {
            number: g + 1,
            y: self.y0 + g as f64 * self.spec.girder_spacing,
            nodes: (0..=ne).map(|l| self.node(base, l, g)).collect(),
            neutral_axis_height: sec.neutral_axis_height,
        }
    }

    /// Whether transverse grid line `line` is a diaphragm line: Some(true) an end
    /// diaphragm, Some(false) an intermediate one, None a deck strip. Diaphragm stations
    /// snap to the nearest grid line.
    fn diaphragm_line(&self, line: usize) -> Option<bool> {
        let ne = self.spec.elements_per_girder;
        self.stations.iter().find_map(|&f| {
            if (f * ne as f64).round() as usize == line {
                Some(line == 0 || line == ne)
            } else {
                None
            }
        })
    }

    /// The transverse members (diaphragm or deck strip) between the girders on grid line
    /// `line` of a span.
    fn add_transverse_line(
        &mut self,
        base: usize,
        line: usize,
        dx: f64,
        prefix: &str,
    ) -> Result<(), BridgeError> {
        let ne = self.spec.elements_per_girder;
        let tributary = if line == 0 || line == ne {
            dx / 2.0
        } else {
            dx
        };
        let ferr = |field: &str, message: String| grid_err(self.path, field, message);
        let secs = self.sections;
        let (section, group, source) = match self.diaphragm_line(line) {
            Some(true) => {
                let sec = secs.end_diaphragm.as_ref().or(secs.diaphragm.as_ref()).ok_or_else(|| {
                    ferr(
                        "end_diaphragm",
                        "diaphragm stations include the span ends but neither [end_diaphragm] nor [diaphragm] is given".into(),
                    )
                })?;
                let src = if secs.end_diaphragm.is_some() {
                    "end_diaphragm"
                } else {
                    "diaphragm"
                };
                (sec.section.clone(), "diaphragm-end", src)
            }
            Some(false) => {
                let sec = secs.diaphragm.as_ref().ok_or_else(|| {
                    ferr(
                        "diaphragm",
                        "diaphragm stations are given but [diaphragm] is missing".into(),
                    )
                })?;
                (sec.section.clone(), "diaphragm", "diaphragm")
            }
            None => {
                let dk = secs.deck.as_ref().ok_or_else(|| {
                    ferr(
                        "deck",
                        "missing the [deck] plate (thickness, E) for the transverse strips".into(),
                    )
                })?;
                (deck_strip(dk, tributary), "deck", "deck")
            }
        };
        for g in 0..self.spec.girders - 1 {
            self.elements.push(Element {
                id: self.elements.len(),
                nodes: [self.node(base, line, g), self.node(base, line, g + 1)],
                group: format!("{prefix}{group}"),
                section: section.clone(),
                vecxz: [0.0, 0.0, 1.0],
                source: source.into(),
            });
        }
        Ok(())
    }
}

fn explicit_bridge(
    spec: &BridgeSpec,
    ex: &ExplicitSpec,
    path: &Path,
) -> Result<Bridge, BridgeError> {
    let fe_path = path.parent().unwrap_or(Path::new(".")).join(&ex.fe_model);
    let fe = read_fe_model(&fe_path)?;
    let girders = explicit_girder_lines(ex, &fe, path, &fe_path)?;
    let x0 = girders
        .iter()
        .map(|g| fe.nodes[g.nodes[0]].xyz[0])
        .fold(f64::INFINITY, f64::min);
    let x1 = girders
        .iter()
        .map(|g| fe.nodes[*g.nodes.last().unwrap()].xyz[0])
        .fold(f64::NEG_INFINITY, f64::max);
    Ok(Bridge {
        name: spec.name.clone(),
        fe,
        spans: vec![Span {
            number: 1,
            x_start: x0,
            length: x1 - x0,
            girders,
        }],
        approach_length: spec.approach_length,
        deck_width: spec.deck_width,
        lanes: spec.lanes.clone(),
        damping: spec.damping.clone(),
        spec: None,
    })
}

/// The FE model an explicit bridge points to, in the export format, validated.
fn read_fe_model(fe_path: &Path) -> Result<FeModel, BridgeError> {
    let text = crate::input::read_text(fe_path).map_err(|source| BridgeError::Io {
        file: fe_path.to_path_buf(),
        source,
    })?;
    let export: FeExport = serde_json::from_str(&text).map_err(|e| BridgeError::Parse {
        file: fe_path.to_path_buf(),
        message: format!("line {}, column {}: {e}", e.line(), e.column()),
    })?;
    if export.format != crate::model::fe::EXPORT_FORMAT {
        return Err(BridgeError::Parse {
            file: fe_path.to_path_buf(),
            message: format!(
                "field `format`: expected \"{}\", found \"{}\"",
                crate::model::fe::EXPORT_FORMAT,
                export.format
            ),
        });
    }
    let fe = FeModel::from_export(&export);
    fe.validate().map_err(|e| BridgeError::Parse {
        file: fe_path.to_path_buf(),
        message: e.to_string(),
    })?;
    Ok(fe)
}

/// The girder lines of an explicit bridge: node ids that exist, with x increasing along each.
fn explicit_girder_lines(
    ex: &ExplicitSpec,
    fe: &FeModel,
    path: &Path,
    fe_path: &Path,
) -> Result<Vec<GirderLine>, BridgeError> {
    let ferr = |field: &str, message: String| BridgeError::Field {
        file: path.to_path_buf(),
        field: field.to_string(),
        message,
    };
    if ex.girder_lines.is_empty() {
        return Err(ferr(
            "explicit.girder_lines",
            "expected at least one line of node ids".into(),
        ));
    }
    let mut girders = Vec::new();
    for (g, line) in ex.girder_lines.iter().enumerate() {
        let field = format!("explicit.girder_lines[{g}]");
        if line.len() < 2 {
            return Err(ferr(&field, "expected at least two node ids".into()));
        }
        if let Some(&n) = line.iter().find(|&&n| n >= fe.nodes.len()) {
            return Err(ferr(
                &field,
                format!("node {n} does not exist in {}", fe_path.display()),
            ));
        }
        let xs: Vec<f64> = line.iter().map(|&n| fe.nodes[n].xyz[0]).collect();
        if xs.windows(2).any(|w| w[1] <= w[0]) {
            return Err(ferr(
                &field,
                "node x coordinates must increase along the line".into(),
            ));
        }
        girders.push(GirderLine {
            number: g + 1,
            y: fe.nodes[line[0]].xyz[1],
            nodes: line.clone(),
            neutral_axis_height: ex.neutral_axis_heights.get(g).copied().unwrap_or(0.5),
        });
    }
    Ok(girders)
}
