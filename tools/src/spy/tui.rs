//! The interactive loop: redraw about ten times a second from the live monitor, keys move the
//! selection, pause the display or quit. The key handling is a pure state machine ([`Ui`]) so it
//! is tested without a terminal.

use std::io::IsTerminal;
use std::time::Duration;

use anyhow::Context;
use ratatui::DefaultTerminal;
use ratatui::crossterm::event::{self, Event, KeyCode, KeyEventKind, KeyModifiers};

use super::fields::FieldHistory;
use lcm::utime_now as now_utime;

use super::live::LiveMonitor;
use super::monitor::Snapshot;
use super::render::{View, draw};

const FRAME: Duration = Duration::from_millis(100);

/// What a key asks for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Key {
    /// Select the channel above (↑, `k`).
    Up,
    /// Select the channel below (↓, `j`).
    Down,
    /// Pause or resume updates (`p`, space).
    Pause,
    /// Leave (`q`, Esc, Ctrl-C).
    Quit,
}

/// Selection (by channel name, so a new channel sorting before it does not move it) and pause.
#[derive(Debug, Clone, Default)]
pub struct Ui {
    /// The selected channel's name (None: the first channel).
    pub selected: Option<String>,
    /// Updates paused: the screen keeps the snapshot it had.
    pub paused: bool,
    /// A quit key was pressed.
    pub quit: bool,
}

impl Ui {
    /// The selected channel's index in `snap` (the first channel when none is selected yet).
    pub fn index(&self, snap: &Snapshot) -> usize {
        self.selected
            .as_deref()
            .and_then(|name| snap.channels.iter().position(|c| c.channel == name))
            .unwrap_or(0)
    }

    /// Apply one key to the selection (clamped to `snap`'s channels) or the flags.
    pub fn key(&mut self, key: Key, snap: &Snapshot) {
        let n = snap.channels.len();
        let i = self.index(snap);
        let move_to = |j: usize| snap.channels.get(j).map(|c| c.channel.clone());
        match key {
            Key::Up if n > 0 => self.selected = move_to(i.saturating_sub(1)),
            Key::Down if n > 0 => self.selected = move_to((i + 1).min(n - 1)),
            Key::Up | Key::Down => {}
            Key::Pause => self.paused = !self.paused,
            Key::Quit => self.quit = true,
        }
    }
}

fn map_key(ev: &Event) -> Option<Key> {
    let Event::Key(k) = ev else { return None };
    if k.kind != KeyEventKind::Press {
        return None;
    }
    match k.code {
        KeyCode::Up | KeyCode::Char('k') => Some(Key::Up),
        KeyCode::Down | KeyCode::Char('j') => Some(Key::Down),
        KeyCode::Char('p') | KeyCode::Char(' ') => Some(Key::Pause),
        KeyCode::Char('q') | KeyCode::Esc => Some(Key::Quit),
        KeyCode::Char('c') if k.modifiers.contains(KeyModifiers::CONTROL) => Some(Key::Quit),
        _ => None,
    }
}

/// Runs the UI on this terminal until the user quits.
pub fn run(live: &LiveMonitor, url: &str) -> anyhow::Result<()> {
    if !std::io::stdout().is_terminal() {
        anyhow::bail!("stdout is not a terminal: use `hsc-spy --once --json` in scripts");
    }
    let mut terminal = ratatui::try_init().context("starting the terminal UI")?;
    let result = event_loop(&mut terminal, live, url);
    let restored = ratatui::try_restore().context("restoring the terminal");
    result.and(restored)
}

fn event_loop(terminal: &mut DefaultTerminal, live: &LiveMonitor, url: &str) -> anyhow::Result<()> {
    let mut ui = Ui::default();
    let mut snap = live.lock().snapshot(now_utime());
    let mut history = FieldHistory::default();
    while !ui.quit {
        if !ui.paused {
            // Copy out under the lock, draw without it: the receive thread waits on the lock.
            let m = &mut *live.lock();
            snap = m.snapshot(now_utime());
            let i = ui.index(&snap);
            history = snap
                .channels
                .get(i)
                .and_then(|c| m.history(&c.channel))
                .cloned()
                .unwrap_or_default();
        }
        let view = View {
            snapshot: &snap,
            selected: ui.index(&snap),
            paused: ui.paused,
            url,
            history: Some(&history),
        };
        terminal.draw(|f| draw(f, &view)).context("drawing")?;
        if event::poll(FRAME).context("reading the keyboard")? {
            let ev = event::read().context("reading the keyboard")?;
            if let Some(k) = map_key(&ev) {
                ui.key(k, &snap);
            }
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::schema::Registry;
    use crate::spy::monitor::Monitor;
    use ratatui::crossterm::event::KeyEvent;

    fn snap(names: &[&str]) -> Snapshot {
        let mut m = Monitor::new(Registry::default(), 2_000_000);
        for n in names {
            m.ingest(n, &[0; 8], 1);
        }
        m.snapshot(2)
    }

    #[test]
    fn selection_follows_the_channel_and_stops_at_the_ends() {
        let s = snap(&["B", "D"]);
        let mut ui = Ui::default();
        assert_eq!(ui.index(&s), 0);
        ui.key(Key::Up, &s);
        assert_eq!(ui.selected.as_deref(), Some("B"));
        ui.key(Key::Down, &s);
        ui.key(Key::Down, &s);
        assert_eq!(ui.selected.as_deref(), Some("D"));
        // A new channel sorting first does not move the selection off D.
        let s2 = snap(&["A", "B", "D"]);
        assert_eq!(ui.index(&s2), 2);
        ui.key(Key::Up, &s2);
        assert_eq!(ui.selected.as_deref(), Some("B"));
        ui.key(Key::Pause, &s2);
        assert!(ui.paused);
        ui.key(Key::Pause, &s2);
        assert!(!ui.paused);
        ui.key(Key::Up, &snap(&[]));
        ui.key(Key::Quit, &s2);
        assert!(ui.quit);
    }

    #[test]
    fn keys() {
        let press = |c| Event::Key(KeyEvent::new(c, KeyModifiers::NONE));
        assert_eq!(map_key(&press(KeyCode::Up)), Some(Key::Up));
        assert_eq!(map_key(&press(KeyCode::Down)), Some(Key::Down));
        assert_eq!(map_key(&press(KeyCode::Char('p'))), Some(Key::Pause));
        assert_eq!(map_key(&press(KeyCode::Char('q'))), Some(Key::Quit));
        assert_eq!(map_key(&press(KeyCode::Char('x'))), None);
        let ctrl_c = Event::Key(KeyEvent::new(KeyCode::Char('c'), KeyModifiers::CONTROL));
        assert_eq!(map_key(&ctrl_c), Some(Key::Quit));
    }
}
