//! Drawing one frame of the TUI from a [`Snapshot`]: the daemon header (from `HSC_STATUS`, with
//! the serial link when the daemon runs the hardware set; text from [`header_lines`]), the
//! channel table, and the selected channel's decoded fields with a sparkline each. No terminal
//! here: it draws into any ratatui backend, so tests render into a `TestBackend`.

use hsc_lcmtypes::channels::names;
use ratatui::Frame;
use ratatui::layout::{Constraint, Layout, Rect};
use ratatui::style::{Modifier, Style};
use ratatui::text::Line;
use ratatui::widgets::{Block, Borders, Cell, Paragraph, Row, Table, TableState};

use super::fields::{self, FieldHistory};
use super::link::LinkSummary;
use super::monitor::{ChannelSnapshot, Snapshot};
use super::status::StatusSummary;

/// Sparkline glyphs, lowest first (level 0 is a blank: not a finite number).
const BARS: [char; 9] = [' ', '▁', '▂', '▃', '▄', '▅', '▆', '▇', '█'];

/// What one frame shows.
#[derive(Debug, Clone, Copy)]
pub struct View<'a> {
    /// The state to draw.
    pub snapshot: &'a Snapshot,
    /// Index into `snapshot.channels` (clamped when drawing).
    pub selected: usize,
    /// Updates are paused (the header says so).
    pub paused: bool,
    /// The bus URL, for the header.
    pub url: &'a str,
    /// The selected channel's field histories.
    pub history: Option<&'a FieldHistory>,
}

/// Draws the whole screen.
pub fn draw(frame: &mut Frame, view: &View) {
    let header_lines = header_lines(view);
    // Borders plus the lines: the link line comes and goes with the driver set.
    let header_height = u16::try_from(header_lines.len() + 2).unwrap_or(u16::MAX);
    let [header, channels, detail, keys] = Layout::vertical([
        Constraint::Length(header_height),
        Constraint::Percentage(45),
        Constraint::Min(3),
        Constraint::Length(1),
    ])
    .areas(frame.area());
    draw_header(frame, header, view, header_lines);
    draw_channels(frame, channels, view);
    draw_detail(frame, detail, view);
    frame.render_widget(Paragraph::new("↑/↓ select   p pause/resume   q quit"), keys);
}

/// The header's text: the daemon and loop lines from the newest status, the world line when a
/// driving world feeds hscd (road torque, the simulated hands), the link line when that status
/// has a link (hardware driver set), then the channel and message totals.
pub fn header_lines(view: &View) -> Vec<String> {
    let status = view.snapshot.status.as_ref();
    let mut lines = match status.and_then(StatusSummary::from_value) {
        Some(s) => {
            // A daemon that died leaves its last status on screen: say how old it is.
            let age = view
                .snapshot
                .channels
                .iter()
                .find(|c| c.channel == names::STATUS)
                .and_then(|c| c.figures.last_utime)
                .map(|t| (view.snapshot.now_utime - t) as f64 / 1e6);
            let age = age.map_or(String::new(), |a| format!("  (status {a:.1} s ago)"));
            vec![
                format!("daemon {}{age}", s.state_line()),
                format!("loop   {}", s.timing_line()),
            ]
        }
        None => vec![
            "daemon: no HSC_STATUS received yet".to_owned(),
            String::new(),
        ],
    };
    if let Some(world) = status
        .and_then(StatusSummary::from_value)
        .and_then(|s| s.world.line())
    {
        lines.push(format!("world  {world}"));
    }
    if let Some(link) = status.and_then(LinkSummary::from_status) {
        lines.push(format!("link   {}", link.line()));
    }
    let total: u64 = view.snapshot.channels.iter().map(|c| c.figures.count).sum();
    lines.push(format!(
        "{} channels, {} messages",
        view.snapshot.channels.len(),
        total
    ));
    lines
}

fn draw_header(frame: &mut Frame, area: Rect, view: &View, lines: Vec<String>) {
    let title = format!(
        " hsc-spy  {}{} ",
        view.url,
        if view.paused { "  [PAUSED]" } else { "" }
    );
    let lines: Vec<Line> = lines.into_iter().map(Line::from).collect();
    frame.render_widget(
        Paragraph::new(lines).block(Block::default().borders(Borders::ALL).title(title)),
        area,
    );
}

fn type_label(c: &ChannelSnapshot) -> String {
    match (&c.type_name, c.fingerprint) {
        (Some(t), _) => t.clone(),
        (None, Some(fp)) => format!("? {fp:016x}"),
        (None, None) => "? (short)".to_owned(),
    }
}

fn draw_channels(frame: &mut Frame, area: Rect, view: &View) {
    let header = Row::new([
        "channel",
        "type",
        "count",
        "Hz",
        "jitter ms",
        "kB/s",
        "undecod",
    ])
    .style(Style::default().add_modifier(Modifier::BOLD));
    let rows = view.snapshot.channels.iter().map(|c| {
        let f = &c.figures;
        Row::new([
            Cell::from(c.channel.clone()),
            Cell::from(type_label(c)),
            Cell::from(f.count.to_string()),
            Cell::from(format!("{:.1}", f.rate_hz)),
            Cell::from(format!("{:.3}", f.jitter_us / 1000.0)),
            Cell::from(format!("{:.2}", f.bandwidth_bps / 1000.0)),
            Cell::from(c.undecodable.to_string()),
        ])
    });
    let table = Table::new(
        rows,
        [
            Constraint::Fill(3),
            Constraint::Fill(3),
            Constraint::Length(9),
            Constraint::Length(8),
            Constraint::Length(9),
            Constraint::Length(9),
            Constraint::Length(7),
        ],
    )
    .header(header)
    .row_highlight_style(Style::default().add_modifier(Modifier::REVERSED))
    .block(Block::default().borders(Borders::ALL).title(" channels "));
    let mut state = TableState::default();
    if !view.snapshot.channels.is_empty() {
        state.select(Some(view.selected.min(view.snapshot.channels.len() - 1)));
    }
    frame.render_stateful_widget(table, area, &mut state);
}

/// The newest `width` samples of a field as sparkline glyphs.
fn sparkline(history: Option<&FieldHistory>, path: &str, width: usize) -> String {
    let Some(series) = history.and_then(|h| h.series(path)) else {
        return String::new();
    };
    let levels = fields::sparkline_levels(series, 8);
    let skip = levels.len().saturating_sub(width);
    levels[skip..]
        .iter()
        .map(|&l| BARS[l.min(8) as usize])
        .collect()
}

fn draw_detail(frame: &mut Frame, area: Rect, view: &View) {
    let selected = view.snapshot.channels.get(
        view.selected
            .min(view.snapshot.channels.len().saturating_sub(1)),
    );
    let Some(c) = selected else {
        frame.render_widget(
            Paragraph::new("waiting for messages…")
                .block(Block::default().borders(Borders::ALL).title(" fields ")),
            area,
        );
        return;
    };
    let title = format!(" {} ({}) ", c.channel, type_label(c));
    let block = Block::default().borders(Borders::ALL).title(title);
    let Some(last) = &c.last else {
        let why = c
            .last_error
            .clone()
            .unwrap_or_else(|| "nothing decoded yet".to_owned());
        frame.render_widget(
            Paragraph::new(format!("not decodable: {why} (pass --types DIR)")).block(block),
            area,
        );
        return;
    };
    let spark_width = usize::from(area.width / 3).max(8);
    let rows = fields::rows(last).into_iter().map(|r| {
        let spark = if r.number.is_some() {
            sparkline(view.history, &r.path, spark_width)
        } else {
            String::new()
        };
        Row::new([Cell::from(r.path), Cell::from(r.text), Cell::from(spark)])
    });
    let table = Table::new(
        rows,
        [
            Constraint::Fill(2),
            Constraint::Fill(2),
            Constraint::Length(u16::try_from(spark_width).unwrap_or(u16::MAX)),
        ],
    )
    .block(block);
    frame.render_widget(table, area);
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::schema::Registry;
    use crate::spy::monitor::{DEFAULT_WINDOW_US, Monitor};
    use hsc_lcmtypes::{Message, hsc};
    use ratatui::Terminal;
    use ratatui::backend::TestBackend;

    fn screen(m: &mut Monitor, selected: usize, paused: bool) -> String {
        let snap = m.snapshot(3_000_000);
        let name = snap.channels.get(selected).map(|c| c.channel.clone());
        let history = name.as_deref().and_then(|n| m.history(n));
        let mut term = match Terminal::new(TestBackend::new(140, 40)) {
            Ok(t) => t,
            Err(e) => panic!("test backend: {e}"),
        };
        let view = View {
            snapshot: &snap,
            selected,
            paused,
            url: "udpm://239.255.76.67:7667?ttl=0",
            history,
        };
        if let Err(e) = term.draw(|f| draw(f, &view)) {
            panic!("draw: {e}");
        }
        let buf = term.backend().buffer();
        let mut out = String::new();
        for y in 0..buf.area.height {
            for x in 0..buf.area.width {
                out.push_str(buf[(x, y)].symbol());
            }
            out.push('\n');
        }
        out
    }

    #[test]
    fn frame_shows_header_channels_and_selected_fields() {
        let mut m = Monitor::new(Registry::hsc().unwrap_or_default(), DEFAULT_WINDOW_US);
        for i in 0..30 {
            let st = hsc::status_t {
                tick: 1000 + i,
                state: hsc::status_t::STATE_RUNNING,
                fault_flags: hsc::wheel_state_t::FAULT_MOTOR,
                lateness_p99_us: 12.0 + (i % 3) as f64,
                driver: "sim".into(),
                ..Default::default()
            };
            let bytes = st.encode().unwrap_or_default();
            m.ingest(names::STATUS, &bytes, 1_000_000 + i * 60_000);
        }
        let w = hsc::wheel_state_t {
            angle_rad: 0.25,
            ..Default::default()
        };
        m.ingest(
            "HSC_WHEEL_STATE",
            &w.encode().unwrap_or_default(),
            2_900_000,
        );
        m.ingest("MYSTERY", &[7; 16], 2_950_000);

        // Channels sort by name: HSC_STATUS, HSC_WHEEL_STATE, MYSTERY; select the status.
        let s = screen(&mut m, 0, false);
        assert!(
            s.contains("hsc-spy  udpm://239.255.76.67:7667?ttl=0"),
            "{s}"
        );
        assert!(
            s.contains("daemon RUNNING  faults: MOTOR  driver sim"),
            "{s}"
        );
        assert!(
            s.contains("loop   tick 1029  period 0 µs  lateness p50 0.0 / p99 14.0"),
            "{s}"
        );
        assert!(s.contains("3 channels, 32 messages"), "{s}");
        assert!(
            !s.contains("link   "),
            "the simulated set has no link line:\n{s}"
        );
        // The newest status arrived at 2.74 s, the frame is drawn at 3 s.
        assert!(s.contains("(status 0.3 s ago)"), "{s}");
        for needle in [
            "HSC_STATUS",
            "hsc.status_t",
            "HSC_WHEEL_STATE",
            "hsc.wheel_state_t",
        ] {
            assert!(s.contains(needle), "{needle} missing:\n{s}");
        }
        assert!(
            s.contains("MYSTERY") && s.contains("? 0707070707070707"),
            "{s}"
        );
        // The selected channel's fields, with a sparkline where the value moved.
        assert!(s.contains(" HSC_STATUS (hsc.status_t) "), "{s}");
        let lateness = s.lines().find(|l| l.contains("lateness_p99_us"));
        let Some(lateness) = lateness else {
            panic!("no lateness row:\n{s}")
        };
        assert!(lateness.contains("14.0"), "{lateness}");
        assert!(
            lateness.contains('█') && lateness.contains('▁'),
            "{lateness}"
        );
        assert!(!s.contains("[PAUSED]"));

        // Another selection, paused, and an undecodable channel's reason.
        let s = screen(&mut m, 2, true);
        assert!(s.contains("[PAUSED]"), "{s}");
        assert!(s.contains("not decodable: unknown fingerprint"), "{s}");
        let s = screen(&mut m, 1, false);
        assert!(s.contains("angle_rad") && s.contains("0.25"), "{s}");
    }

    #[test]
    fn header_shows_the_link_of_the_hardware_set() {
        let mut m = Monitor::new(Registry::hsc().unwrap_or_default(), DEFAULT_WINDOW_US);
        let st = hsc::status_t {
            state: hsc::status_t::STATE_IDLE,
            driver: "hardware".into(),
            link_connected: true,
            link_rtt_samples: 40,
            link_rtt_mean_us: 950.0,
            link_rtt_last_us: 901.0,
            link_rtt_max_us: 3100.0,
            link_frames_rx: 5000,
            link_frames_tx: 4990,
            link_crc_errors: 1,
            link_reconnects: 2,
            ..Default::default()
        };
        m.ingest(names::STATUS, &st.encode().unwrap_or_default(), 2_000_000);
        let snap = m.snapshot(3_000_000);
        let view = View {
            snapshot: &snap,
            selected: 0,
            paused: false,
            url: "memq://",
            history: None,
        };
        let lines = header_lines(&view);
        assert_eq!(lines.len(), 4, "{lines:?}");
        assert!(lines[0].starts_with("daemon IDLE"), "{lines:?}");
        assert!(lines[1].starts_with("loop   tick 0"), "{lines:?}");
        assert_eq!(
            lines[2],
            "link   connected  rtt mean 950 / last 901 / max 3100 µs (40 round trips)  \
             frames rx 5000 / tx 4990  errors crc 1 / frame 0  reconnects 2"
        );
        assert_eq!(lines[3], "1 channels, 1 messages");
        // The drawn frame has room for all four lines (the header grows by one).
        let s = screen(&mut m, 0, false);
        assert!(
            s.contains("link   connected  rtt mean 950 / last 901 / max 3100 µs"),
            "{s}"
        );
        assert!(s.contains("1 channels, 1 messages"), "{s}");

        // A link that went away says so.
        let down = hsc::status_t {
            link_connected: false,
            ..st
        };
        m.ingest(names::STATUS, &down.encode().unwrap_or_default(), 2_500_000);
        let s = screen(&mut m, 0, false);
        assert!(s.contains("link   DISCONNECTED  rtt mean 950"), "{s}");
    }

    #[test]
    fn empty_bus() {
        let mut m = Monitor::new(Registry::default(), DEFAULT_WINDOW_US);
        let s = screen(&mut m, 5, false);
        assert!(s.contains("no HSC_STATUS received yet"), "{s}");
        assert!(s.contains("waiting for messages"), "{s}");
    }
}
