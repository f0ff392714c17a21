//! What a sweep's rows say, per series (controller and mode): the worst and best settling
//! time at each seek length, or at each resonance shift, over every other axis (drive
//! cases, Td, seeds, both directions), and the text tables of `summary.txt`.

use super::run::CaseRow;

/// Which settling window.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Window {
    /// ±5 % of the seek length (the paper's).
    Paper5Pct,
    /// The track window (±10 % of the track pitch).
    Track,
}

impl Window {
    /// The settling time of a row under this window, ms.
    pub fn of(self, r: &CaseRow) -> Option<f64> {
        match self {
            Window::Paper5Pct => r.settling_5pct_ms,
            Window::Track => r.settling_track_ms,
        }
    }

    /// In words.
    pub fn describe(self) -> &'static str {
        match self {
            Window::Paper5Pct => "±5 % of the seek length",
            Window::Track => "track window, ±10 % of a 250 nm pitch",
        }
    }
}

/// One point of a series: the worst and the best settling time over the cases at one x.
#[derive(Clone, Debug, PartialEq)]
pub struct Point {
    /// The x value (|length| in µm, or the shift in %).
    pub x: f64,
    /// Worst settling time, ms; `None` if some case did not settle.
    pub worst_ms: Option<f64>,
    /// Best settling time, ms; `None` if no case settled.
    pub best_ms: Option<f64>,
    /// Cases at this x.
    pub cases: usize,
    /// Of which settled.
    pub settled: usize,
}

/// A series: its name (`controller mode`) and its points in increasing x.
#[derive(Clone, Debug, PartialEq)]
pub struct Series {
    /// `controller mode`.
    pub name: String,
    /// Points, x increasing.
    pub points: Vec<Point>,
}

/// The series of `rows` (in order of first appearance), one point per distinct
/// `x(row)`; rows for which `x` gives `None` are left out.
pub fn series_by(
    rows: &[CaseRow],
    window: Window,
    x: impl Fn(&CaseRow) -> Option<f64>,
) -> Vec<Series> {
    let mut names: Vec<String> = Vec::new();
    // (x, settling) of each series' rows.
    let mut values: Vec<Vec<(f64, Option<f64>)>> = Vec::new();
    for r in rows {
        let n = r.series();
        let k = match names.iter().position(|m| *m == n) {
            Some(k) => k,
            None => {
                names.push(n);
                values.push(Vec::new());
                names.len() - 1
            }
        };
        if let Some(xv) = x(r) {
            values[k].push((xv, window.of(r)));
        }
    }
    names
        .into_iter()
        .zip(values)
        .map(|(name, mut v)| {
            v.sort_by(|a, b| a.0.total_cmp(&b.0));
            let points = v
                .chunk_by(|a, b| a.0 == b.0)
                .map(|at| {
                    let settled: Vec<f64> = at.iter().filter_map(|p| p.1).collect();
                    let worst_ms = if settled.len() == at.len() {
                        settled.iter().copied().reduce(f64::max)
                    } else {
                        None
                    };
                    Point {
                        x: at[0].0,
                        worst_ms,
                        best_ms: settled.iter().copied().reduce(f64::min),
                        cases: at.len(),
                        settled: settled.len(),
                    }
                })
                .collect();
            Series { name, points }
        })
        .collect()
}

/// The series against |seek length|.
pub fn by_length(rows: &[CaseRow], window: Window) -> Vec<Series> {
    series_by(rows, window, |r| Some(r.length_um.abs()))
}

/// The common resonance shift of a row (VCM and PZT shifted alike, no resonance on its
/// own), if it has one.
pub fn common_shift_pct(r: &CaseRow) -> Option<f64> {
    let v = &r.variation;
    let each_alike = v.each.iter().all(|(shift, _)| shift == 0.0);
    (each_alike && v.vcm_resonance_shift_pct == v.pzt_resonance_shift_pct)
        .then_some(v.vcm_resonance_shift_pct)
}

/// The series against the common resonance shift, when the rows have more than one
/// shift and every row has a common one.
pub fn by_shift(rows: &[CaseRow], window: Window) -> Option<Vec<Series>> {
    if rows.iter().any(|r| common_shift_pct(r).is_none()) {
        return None;
    }
    let mut shifts: Vec<f64> = rows.iter().filter_map(common_shift_pct).collect();
    shifts.sort_by(f64::total_cmp);
    shifts.dedup();
    (shifts.len() > 1).then(|| series_by(rows, window, common_shift_pct))
}

fn cell(v: Option<f64>) -> String {
    v.map_or_else(|| "never".to_owned(), |x| format!("{x:.3}"))
}

/// A text table: one row per x, one column per series, the worst settling time (ms;
/// `never` when a case did not settle in the record).
pub fn table(x_name: &str, series: &[Series]) -> String {
    let mut xs: Vec<f64> = series
        .iter()
        .flat_map(|s| s.points.iter().map(|p| p.x))
        .collect();
    xs.sort_by(f64::total_cmp);
    xs.dedup();
    let width = series
        .iter()
        .map(|s| s.name.len())
        .max()
        .unwrap_or(0)
        .max(8);
    let mut out = format!("{x_name:>10}");
    for s in series {
        out.push_str(&format!("  {:>width$}", s.name));
    }
    out.push('\n');
    for x in xs {
        out.push_str(&format!("{x:>10}"));
        for s in series {
            let c = s
                .points
                .iter()
                .find(|p| p.x == x)
                .map_or_else(|| "-".to_owned(), |p| cell(p.worst_ms));
            out.push_str(&format!("  {c:>width$}"));
        }
        out.push('\n');
    }
    out
}

/// `summary.txt`: per series the counts, then the tables against length (and shift, when
/// the sweep varies it) under both windows.
pub fn render(rows: &[CaseRow]) -> String {
    let mut out = String::new();
    let series = by_length(rows, Window::Paper5Pct);
    out.push_str(
        "series                       cases  settled ±5 %  settled track  worst ±5 % (ms)\n",
    );
    let track = by_length(rows, Window::Track);
    for (s, t) in series.iter().zip(&track) {
        let cases: usize = s.points.iter().map(|p| p.cases).sum();
        let settled: usize = s.points.iter().map(|p| p.settled).sum();
        let settled_t: usize = t.points.iter().map(|p| p.settled).sum();
        let worst = if settled == cases {
            cell(s.points.iter().filter_map(|p| p.worst_ms).reduce(f64::max))
        } else {
            "never".to_owned()
        };
        out.push_str(&format!(
            "{:<28} {cases:>6}  {settled:>12}  {settled_t:>13}  {worst:>15}\n",
            s.name
        ));
    }
    let per_cell = series
        .first()
        .and_then(|s| s.points.first())
        .map_or(0, |p| p.cases);
    for (w, ser) in [(Window::Paper5Pct, &series), (Window::Track, &track)] {
        out.push_str(&format!(
            "\nsettling time (ms), {}, worst of {per_cell} case(s) per cell (drive cases, Td, \
             seeds, both directions)\n",
            w.describe()
        ));
        out.push_str(&table("|L| (µm)", ser));
    }
    if let Some(shift) = by_shift(rows, Window::Paper5Pct) {
        out.push_str(
            "\nsettling time (ms), ±5 %, worst over the sweep's lengths, against the common \
             resonance shift\n",
        );
        out.push_str(&table("shift (%)", &shift));
        // Per series, one column per length: where along the shift each length settles.
        let mut lengths: Vec<f64> = rows.iter().map(|r| r.length_um.abs()).collect();
        lengths.sort_by(f64::total_cmp);
        lengths.dedup();
        if lengths.len() <= 12 {
            for s in &shift {
                let per_length: Vec<Series> = lengths
                    .iter()
                    .map(|&l| {
                        let mine: Vec<CaseRow> = rows
                            .iter()
                            .filter(|r| r.series() == s.name && r.length_um.abs() == l)
                            .cloned()
                            .collect();
                        let points = series_by(&mine, Window::Paper5Pct, common_shift_pct)
                            .pop()
                            .map(|one| one.points)
                            .unwrap_or_default();
                        Series {
                            name: format!("{l} µm"),
                            points,
                        }
                    })
                    .collect();
                out.push_str(&format!(
                    "\n{}: settling time (ms), ±5 %, per length, against the common resonance \
                     shift\n",
                    s.name
                ));
                out.push_str(&table("shift (%)", &per_length));
            }
        }
    }
    out
}
