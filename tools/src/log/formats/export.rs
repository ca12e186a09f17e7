//! `hsc-log export` for the formats of this module: `--format parquet` and `--format mcap`
//! beside the CSV/JSON-lines export (which [`crate::log::export`] does, unchanged).

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::Context;
use indicatif::{ProgressBar, ProgressStyle};

use super::columns::columns;
use super::docs::Docs;
use super::parquet_out::{Collect, Files, ParquetFile};
use super::session::{Shapes, for_each};
use crate::log::args::{Compression, ExportArgs, Format};
use crate::log::input::{channel_filter, log_files, registry, total_bytes};
use crate::schema::{Decoder, Registry};

/// `hsc-log export`: CSV/JSON lines through the existing exporter, then Parquet and MCAP.
pub fn run(args: &ExportArgs, scenario: Option<&Path>, quiet: bool) -> anyhow::Result<ExitCode> {
    let parquet = args.format.contains(&Format::Parquet);
    let mcap = args.format.contains(&Format::Mcap);
    let text = args
        .format
        .iter()
        .any(|f| matches!(f, Format::Csv | Format::Jsonl | Format::Both));
    if args.compression == Compression::Zstd {
        if !mcap {
            return Err(crate::cli::UsageError(
                "--compression applies to the MCAP export (--format mcap)".into(),
            )
            .into());
        }
        zstd_compiled(cfg!(feature = "mcap-zstd"))?;
    }
    if (text || parquet) && args.out.extension().is_some_and(|e| e == "mcap") {
        return Err(crate::cli::InvalidInput(format!(
            "--out {}: CSV, JSON lines and Parquet go into a directory; export MCAP to a file \
             on its own (--format mcap) or give a directory for all of them",
            args.out.display()
        ))
        .into());
    }
    if text {
        let code = crate::log::export::run(args, quiet)?;
        if code != ExitCode::SUCCESS {
            return Ok(code);
        }
    }
    if parquet {
        export_parquet(args, &args.out, quiet)?;
    }
    if mcap {
        super::mcap_out::export(args, scenario, quiet)?;
    }
    Ok(ExitCode::SUCCESS)
}

pub(crate) fn progress(quiet: bool, total: u64) -> ProgressBar {
    if quiet {
        return ProgressBar::hidden();
    }
    let bar = ProgressBar::new(total);
    if let Ok(style) =
        ProgressStyle::with_template("{msg} [{bar:40}] {bytes}/{total_bytes} ({eta} left)")
    {
        bar.set_style(style.progress_chars("=> "));
    }
    bar
}

/// The first pass: every (channel, type)'s shape.
pub(crate) fn scan(
    reg: &Registry,
    files: &[PathBuf],
    filter: Option<&regex::Regex>,
    bar: &ProgressBar,
) -> anyhow::Result<Shapes> {
    let mut shapes = Shapes::default();
    let mut dec = Decoder::new(reg);
    for_each(
        files,
        filter,
        |n| bar.inc(n),
        |ch, ev| {
            shapes.add_with(&mut dec, ch, ev.data);
            Ok(())
        },
    )?;
    Ok(shapes)
}

fn export_parquet(args: &ExportArgs, out: &Path, quiet: bool) -> anyhow::Result<()> {
    let reg = registry(args.types.types.as_deref())?;
    let docs = Docs::load(args.types.types.as_deref());
    let filter = channel_filter(args.channel.as_deref())?;
    let files = log_files(&args.logs);
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    let bar = progress(quiet, total_bytes(&files) * 2);
    bar.set_message("parquet: scanning");
    let shapes = scan(&reg, &files, filter.as_ref(), &bar)?;
    let names = shapes.names("parquet");
    let mut open: Files = Files::new();
    for (key, (shape, _)) in &shapes.by_key {
        let cols = columns(&reg, &docs, &key.1, shape);
        let path = out.join(&names[key]);
        open.insert(
            key.clone(),
            ParquetFile::create(&path, &key.0, &key.1, shape.clone(), &cols)?,
        );
    }
    bar.set_message("parquet: writing");
    let mut key = (String::new(), String::new());
    let mut dec = Decoder::new(&reg);
    for_each(
        &files,
        filter.as_ref(),
        |n| bar.inc(n),
        |ch, ev| {
            // Undecodable messages were counted by the scan; they have no row.
            let Some((idx, t)) = reg
                .type_index_of(ev.data)
                .ok()
                .and_then(|i| reg.type_at(i).map(|t| (i, t)))
            else {
                return Ok(());
            };
            key.0.clear();
            key.0.push_str(ch);
            key.1.clear();
            key.1.push_str(&t.name);
            let Some(f) = open.get_mut(&key) else {
                return Ok(());
            };
            if t.is_fixed_shape() {
                // Every message has the same columns: its scalars in wire order are the row.
                let mut row = Collect(Vec::with_capacity(f.width()));
                if dec.visit_as(idx, ev.data, &mut row).is_ok() {
                    f.push_scalars(ev.timestamp_us, &row.0)?;
                }
            } else if let Ok((_, v)) = reg.decode(ev.data) {
                f.push(ev.timestamp_us, &v)?;
            }
            Ok(())
        },
    )?;
    for (key, f) in open {
        f.finish()
            .with_context(|| format!("writing {}", out.join(&names[&key]).display()))?;
    }
    bar.finish_and_clear();
    for (key, (_, rows)) in &shapes.by_key {
        println!("{} ({rows} rows)", out.join(&names[key]).display());
    }
    for (ch, n) in &shapes.undecodable {
        tracing::warn!(
            "{ch}: {n} messages of unknown type or undecodable (not in the Parquet files; pass --types DIR)"
        );
    }
    Ok(())
}

/// `--compression zstd` needs a build with the `mcap-zstd` feature (`compiled` is
/// `cfg!(feature = "mcap-zstd")`, a parameter so that the refusal is tested in either build).
fn zstd_compiled(compiled: bool) -> Result<(), crate::cli::UsageError> {
    if compiled {
        Ok(())
    } else {
        Err(crate::cli::UsageError(
            "--compression zstd: this hsc-log was built without the `mcap-zstd` feature \
             (cargo build -p hsc-tools --features mcap-zstd)"
                .into(),
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::zstd_compiled;

    /// A build without the feature refuses zstd as a usage error (exit 2) naming the feature;
    /// scripts/test builds with it, so this is where the refusal is checked.
    #[test]
    fn a_build_without_mcap_zstd_refuses_zstd_naming_the_feature() {
        let err = zstd_compiled(false).expect_err("refused");
        assert!(err.0.contains("`mcap-zstd` feature"), "{}", err.0);
        assert!(zstd_compiled(true).is_ok());
    }
}
