//! The default layout of the replay (Rerun blueprint): per run a tab with one small
//! time-series panel per sensor (grouped by quantity, ordered by girder, legends off), the
//! 3D view framed on the instrumented span, an overview of the peaks and the verdict log.
//!
//! Rerun's Rust blueprint builder (0.36.3) has no setter for view properties (plot legend,
//! 3D eye, grid, 2D bounds) although the viewer reads them from the blueprint store at
//! `view/<id>/<Archetype>`; [`send`] therefore logs them into the same blueprint store as the
//! builder's messages before the activation command. It knows Rerun's blueprint store and
//! what the scene and the panels are called; nothing of the campaign's data.

use super::{rr, ExportError, BEST_FIT, BOUND, FAIL, MEASURED, MIDPOINT, PASS};
use rerun::blueprint::{
    Blueprint, BlueprintActivation, BlueprintPanel, ContainerLike, Grid, Horizontal,
    SelectionPanel, Spatial2DView, Spatial3DView, Tabs, TextDocumentView, TextLogView, TimePanel,
    TimeSeriesView, Vertical,
};
use rerun::external::re_sdk_types::blueprint::archetypes as bpa;
use rerun::external::re_sdk_types::blueprint::components::{Eye3DKind, PanelState};
use rerun::external::re_sdk_types::datatypes::{Range1D, Range2D};
use rerun::log::LogMsg;
use rerun::{AsComponents, SerializedComponentBatch};

/// One sensor's panel: its entity root and title.
pub struct Panel {
    pub origin: String,
    pub title: String,
}

/// What one run's tab shows.
pub struct RunLayout {
    pub run: String,
    /// Per quantity (in display order): its name and its sensors' panels, by girder.
    pub groups: Vec<(String, Vec<Panel>)>,
    /// Per quantity: the overview's entity root, title and visible range (x0, x1, y0, y1).
    pub overviews: Vec<(String, String, [f64; 4])>,
    /// The 3D eye: position and target.
    pub eye: ([f32; 3], [f32; 3]),
    pub exaggeration: f64,
}

/// Blueprint properties to add: (view path / archetype name, batches).
type Props = Vec<(String, Vec<SerializedComponentBatch>)>;

fn view_path(c: &ContainerLike) -> String {
    match c {
        ContainerLike::View(v) => v.blueprint_path().to_string(),
        _ => String::new(),
    }
}

/// The blueprint path of a container (`container/<uuid>`). The builder keeps it private;
/// its Debug form carries the id (`… Container { id: <uuid>, …`). None if that changes, and
/// the viewer then opens on its first tab.
fn container_path(c: &ContainerLike) -> Option<String> {
    let dbg = format!("{c:?}");
    let rest = &dbg[dbg.find("id: ")? + 4..];
    let id = rest.split([',', ' ', '}']).next()?;
    (id.len() == 36 && id.chars().all(|ch| ch.is_ascii_hexdigit() || ch == '-'))
        .then(|| format!("container/{id}"))
}

fn prop(props: &mut Props, c: &ContainerLike, name: &str, a: &dyn AsComponents) {
    props.push((
        format!("{}/{name}", view_path(c).trim_start_matches('/')),
        a.as_serialized_batches(),
    ));
}

/// The colours of the series, stated once per tab.
pub fn legend_markdown() -> String {
    let hex = |c: [u8; 4]| format!("#{:02x}{:02x}{:02x}", c[0], c[1], c[2]);
    format!(
        "**Every panel**: measured **white** {} · lower/upper bound **red** {} · midpoint \
         **blue** {} · in-box best fit **orange** {} · outside the bounds: red crosses. \
         Title: sensor, verdict, worst exceedance outside the bounds, or (fit): inside them but \
         explained by no parameter set in the box. **Verdict**: green {} pass, red {} fail.",
        hex(MEASURED),
        hex(BOUND),
        hex(MIDPOINT),
        hex(BEST_FIT),
        hex(PASS),
        hex(FAIL)
    )
}

/// One run's tab: the sensors' panels on the left, the 3D deck, the peak overviews and the
/// verdict log on the right.
fn run_tab(r: &RunLayout, props: &mut Props) -> ContainerLike {
    let left = sensor_panels(r, props);
    let v3 = deck_view(r, props);
    let overviews: Vec<ContainerLike> = r
        .overviews
        .iter()
        .map(|(origin, title, b)| {
            let v: ContainerLike = Spatial2DView::new(title.clone())
                .with_origin(origin.clone())
                .into();
            let range = Range2D {
                x_range: Range1D([b[0], b[1]]),
                y_range: Range1D([b[2], b[3]]),
            };
            prop(
                props,
                &v,
                "VisualBounds2D",
                &bpa::VisualBounds2D::new(range),
            );
            v
        })
        .collect();
    let log: ContainerLike = TextLogView::new(format!("{} verdicts", r.run))
        .with_origin(format!("/verdicts/{}", r.run))
        .into();
    let right = Vertical::new([v3, Horizontal::new(overviews).into(), log])
        .with_row_shares([0.42f32, 0.33, 0.25]);
    Horizontal::new([left.into(), right.into()])
        .with_column_shares([0.64f32, 0.36])
        .with_name(r.run.clone())
        .into()
}

/// The colour legend above one grid of time-series panels per quantity (legends off: the
/// panel titles name the sensors).
fn sensor_panels(r: &RunLayout, props: &mut Props) -> Vertical {
    let legend_off = bpa::PlotLegend::new().with_visible(false);
    let mut grids: Vec<ContainerLike> = Vec::new();
    for (_q, panels) in &r.groups {
        let views: Vec<ContainerLike> = panels
            .iter()
            .map(|p| {
                let v: ContainerLike = TimeSeriesView::new(p.title.clone())
                    .with_origin(p.origin.clone())
                    .into();
                prop(props, &v, "PlotLegend", &legend_off);
                v
            })
            .collect();
        let cols = (views.len() as f64).sqrt().ceil().max(1.0) as u32;
        let cols = if views.len() > 4 { cols.max(4) } else { cols };
        grids.push(Grid::new(views).with_grid_columns(cols).into());
    }
    let legend: ContainerLike = TextDocumentView::new("colours")
        .with_origin("/legend")
        .into();
    let mut left = vec![legend];
    left.extend(grids);
    let n = left.len() - 1;
    let mut shares = vec![0.07f32];
    shares.extend(std::iter::repeat_n(0.93 / n.max(1) as f32, n));
    Vertical::new(left).with_row_shares(shares)
}

/// The 3D deck of the run, seen from the run's eye, without the line grid.
fn deck_view(r: &RunLayout, props: &mut Props) -> ContainerLike {
    let v3: ContainerLike = Spatial3DView::new(format!(
        "{} deck: midpoint dynamic deflection ×{:.0} (blue), measured (white)",
        r.run, r.exaggeration
    ))
    .with_origin("/world")
    .with_contents([
        "+ /world/bridge/**".to_string(),
        format!("+ /world/{}/**", r.run),
    ])
    .into();
    let (pos, target) = r.eye;
    let eye = bpa::EyeControls3D::new()
        .with_kind(Eye3DKind::Orbital)
        .with_position(pos)
        .with_look_target(target)
        .with_eye_up([0.0f32, 0.0, 1.0]);
    prop(props, &v3, "EyeControls3D", &eye);
    prop(
        props,
        &v3,
        "LineGrid3D",
        &bpa::LineGrid3D::new().with_visible(false),
    );
    v3
}

/// The whole layout with its view properties, ready for [`send`]; it opens on the tab of
/// run `active` (the first failing run, say).
pub fn build(runs: &[RunLayout], active: Option<usize>) -> (Blueprint, Props) {
    let mut props = Props::new();
    let mut tabs: Vec<ContainerLike> = runs.iter().map(|r| run_tab(r, &mut props)).collect();
    let active = active.and_then(|i| tabs.get(i)).and_then(container_path);
    tabs.push(
        TimeSeriesView::new("road profile [mm] against distance (timeline position_mm)")
            .with_origin("/road")
            .into(),
    );
    // Open on the time since the truck entered the bridge; the real time and the position
    // along the bridge are the other timelines. The side panels start collapsed so that
    // the panels get the window.
    let mut root = Tabs::new(tabs);
    if let Some(path) = active {
        root = root.with_active_tab(path);
    }
    let bp = Blueprint::new(root)
        .with_blueprint_panel(BlueprintPanel::new().with_state(PanelState::Collapsed))
        .with_selection_panel(SelectionPanel::new().with_state(PanelState::Collapsed))
        .with_time_panel(
            TimePanel::new()
                .with_timeline("since_entry")
                .with_state(PanelState::Collapsed),
        );
    (bp, props)
}

/// Sends the blueprint and its view properties to `rec` as one blueprint store.
pub fn send(rec: &rerun::RecordingStream, bp: Blueprint, props: Props) -> Result<(), ExportError> {
    let (tmp, storage) = rerun::RecordingStreamBuilder::new("bridgebounds")
        .blueprint()
        .memory()
        .map_err(rr)?;
    bp.send(
        &tmp,
        BlueprintActivation {
            make_active: true,
            make_default: true,
        },
    )
    .map_err(rr)?;
    let msgs = storage.take();
    let Some(cmd) = msgs.iter().find_map(|m| match m {
        LogMsg::BlueprintActivationCommand(c) => Some(c.clone()),
        _ => None,
    }) else {
        return Err(ExportError::Rerun(
            "the blueprint builder sent no activation command".into(),
        ));
    };
    let id = cmd.blueprint_id.clone();
    let mut out: Vec<LogMsg> = msgs
        .into_iter()
        .filter(|m| m.store_id() == &id && !matches!(m, LogMsg::BlueprintActivationCommand(_)))
        .collect();
    let (extra, storage2) = rerun::RecordingStreamBuilder::new("bridgebounds")
        .recording_id(id.recording_id().clone())
        .blueprint()
        .memory()
        .map_err(rr)?;
    extra.set_time_sequence("blueprint", 0);
    for (path, batches) in props {
        extra
            .log_serialized_batches(path.as_str(), false, batches)
            .map_err(rr)?;
    }
    out.extend(
        storage2
            .take()
            .into_iter()
            .filter(|m| m.store_id() == &id && matches!(m, LogMsg::ArrowMsg(..))),
    );
    rec.send_blueprint(out, cmd);
    Ok(())
}
