//! Reading a session for the column formats: every event of every file in order, borrowed from
//! the reader (no copy), and the first pass that learns each (channel, type)'s [`Shape`].

use std::collections::BTreeMap;
use std::path::PathBuf;

use anyhow::Context;
use lcm::log::{EventRef, LogReader};
use regex::Regex;

use crate::schema::{Decoder, Registry, Shape};

/// Calls `f` for every event of `files` in order whose channel passes `filter`; `progress`
/// gets the bytes of log read so far in each file.
pub fn for_each(
    files: &[PathBuf],
    filter: Option<&Regex>,
    mut progress: impl FnMut(u64),
    mut f: impl FnMut(&str, &EventRef<'_>) -> anyhow::Result<()>,
) -> anyhow::Result<()> {
    for path in files {
        let mut reader =
            LogReader::open_bulk(path).with_context(|| format!("opening {}", path.display()))?;
        let mut last = 0;
        loop {
            let pos = reader.position();
            progress(pos - last);
            last = pos;
            let Some(ev) = reader
                .next_event_ref()
                .with_context(|| format!("reading {}", path.display()))?
            else {
                break;
            };
            let channel = ev.channel_lossy();
            if filter.is_none_or(|r| r.is_match(&channel)) {
                f(&channel, &ev)?;
            }
        }
    }
    Ok(())
}

/// What the first pass learns per (channel, type name): the shape and the number of messages.
#[derive(Debug, Default)]
pub struct Shapes {
    /// Per (channel, type name): the union shape and the message count.
    pub by_key: BTreeMap<(String, String), (Shape, u64)>,
    /// Messages no known type decodes, per channel.
    pub undecodable: BTreeMap<String, u64>,
}

impl Shapes {
    /// Counts one message and merges its shape (a one-off decoder; [`Shapes::add_with`] reuses one).
    pub fn add(&mut self, reg: &Registry, channel: &str, data: &[u8]) {
        self.add_with(&mut Decoder::new(reg), channel, data);
    }

    /// [`Shapes::add`] with a decoder kept across messages: a fixed-shape type's shape comes
    /// from its first message on the channel, later ones are only validated (the schema
    /// decoder's [`Decoder::validate_as`]: by length for fixed-size types).
    pub fn add_with(&mut self, dec: &mut Decoder<'_>, channel: &str, data: &[u8]) {
        let reg = dec.registry();
        if let Ok(idx) = reg.type_index_of(data) {
            if let Some(t) = reg.type_at(idx).filter(|t| t.is_fixed_shape()) {
                let key = (channel.to_owned(), t.name.to_string());
                if let Some(e) = self.by_key.get_mut(&key) {
                    match dec.validate_as(idx, data) {
                        Ok(()) => e.1 += 1,
                        Err(_) => *self.undecodable.entry(key.0).or_default() += 1,
                    }
                    return;
                }
            }
        }
        match reg.decode(data) {
            Ok((ty, v)) => {
                let e = self
                    .by_key
                    .entry((channel.to_owned(), ty.to_owned()))
                    .or_default();
                e.0.merge(&v);
                e.1 += 1;
            }
            Err(_) => *self.undecodable.entry(channel.to_owned()).or_default() += 1,
        }
    }

    /// Output names `CHANNEL.EXT`, or `CHANNEL.TYPE.EXT` for a channel with several types, as
    /// the CSV export names its files.
    pub fn names(&self, ext: &str) -> BTreeMap<(String, String), String> {
        crate::log::export::file_names(self.by_key.keys(), ext)
    }
}
