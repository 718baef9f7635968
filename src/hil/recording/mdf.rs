//! `ticks.mf4`: the per-tick signals as ASAM MDF 4, written with the `mf4-rs`
//! crate when a recording closes (MDF needs its block links and lengths patched at
//! the end, so a file written during the run would be unreadable after a kill;
//! the CSV tables are the crash-safe record, the MDF is made from `ticks.csv`).
//!
//! One channel group `plant`, master channel `time_s` (plant time), then one
//! 64-bit float channel per numeric column of `ticks.csv`, named as the column
//! (the unit is in the name, as in the CSV) and carrying its unit ([`unit`]; empty
//! for flags and counts). `tests/it/recording.rs` reads it back with Python `asammdf`.
//! The file is written as `ticks.mf4.tmp` (created new, never through a link) and
//! renamed when whole.

use std::fs::File;
use std::io::{BufReader, Read, Seek, SeekFrom};
use std::path::{Path, PathBuf};

use mf4_rs::blocks::common::DataType;
use mf4_rs::writer::MdfWriter;

use super::table::{FIXED_TICK_COLUMNS, TICK_COLUMNS, TickRow};
use crate::hil::rt::plant::COUNTERS;

/// Columns that go into the MDF besides the master (`time_s`): every column but
/// `time_s` itself, the counters' last. Booleans are 0/1, an empty brush damping is NaN.
fn values(r: &TickRow) -> impl Iterator<Item = f64> {
    let b = |x: bool| x as u8 as f64;
    let fixed: [f64; FIXED_TICK_COLUMNS - 1] = [
        r.tick as f64,
        r.wall_ns as f64,
        r.latency_ns as f64,
        r.compute_ns as f64,
        r.overruns as f64,
        b(r.fault),
        b(r.command_stale),
        r.speed_m_per_s,
        r.commanded_force_n,
        r.applied_force_n,
        r.brush_damping_n_s_per_m.unwrap_or(f64::NAN),
        r.collector_disp_m,
        r.collector_vel_m_per_s,
        r.collector_acc_m_per_s2,
        r.brush_upper_n,
        r.brush_lower_n,
        r.rail_upper_m,
        r.rail_lower_m,
        r.span_phase,
        r.position_m,
        b(r.contact_lost),
        b(r.contact_lost_upper),
        b(r.contact_lost_lower),
        r.brush_upper_gap_m,
        r.brush_lower_gap_m,
        r.faults as f64,
        r.rejected_commands as f64,
    ];
    let counters = r.counters().values().map(|(c, v)| c.as_f64(v));
    fixed.into_iter().chain(counters)
}

/// The channel names in the order of [`values`].
fn names() -> impl Iterator<Item = &'static str> {
    TICK_COLUMNS.iter().copied().filter(|c| *c != "time_s")
}

/// The MDF unit of a `ticks.csv` column: a counter's declared unit, else from the
/// column name's suffix (`""`: a flag, a count, a fraction).
pub fn channel_unit(column: &str) -> &'static str {
    match COUNTERS.iter().find(|c| c.name == column) {
        Some(c) => c.unit,
        None => unit(column),
    }
}

/// The unit of a `ticks.csv` column, from its name's suffix (`""`: a flag, a count, a
/// fraction).
pub fn unit(column: &str) -> &'static str {
    const SUFFIXES: [(&str, &str); 9] = [
        ("_n_s_per_m", "N*s/m"),
        ("_m_per_s2", "m/s^2"),
        ("_m_per_s", "m/s"),
        ("_ns", "ns"),
        ("_s", "s"),
        ("_n", "N"),
        ("_m", "m"),
        ("_hz", "Hz"),
        ("_rad", "rad"),
    ];
    SUFFIXES
        .iter()
        .find(|(s, _)| column.ends_with(s))
        .map_or("", |(_, u)| u)
}

/// Rows converted and written at a time: memory stays bounded however long the run.
const CHUNK_ROWS: usize = 4096;

/// Length of `f` up to and including its last newline (a killed run may leave a torn
/// last line; only whole lines are read).
fn whole_lines_len(f: &mut File) -> std::io::Result<u64> {
    let mut end = f.seek(SeekFrom::End(0))?;
    let mut block = [0u8; 4096];
    while end > 0 {
        let start = end.saturating_sub(block.len() as u64);
        let n = (end - start) as usize;
        f.seek(SeekFrom::Start(start))?;
        f.read_exact(&mut block[..n])?;
        if let Some(k) = block[..n].iter().rposition(|&b| b == b'\n') {
            return Ok(start + k as u64 + 1);
        }
        end = start;
    }
    Ok(0)
}

/// Why `ticks.mf4` was not written (`ticks.csv` still holds the same data).
#[derive(Debug, thiserror::Error)]
pub enum MdfError {
    /// The tick table could not be read.
    #[error("{}: {source}", file.display())]
    Table {
        /// `ticks.csv`.
        file: PathBuf,
        /// What reading it said.
        source: std::io::Error,
    },
    /// A row of the tick table does not parse.
    #[error("{}: {source}", file.display())]
    Row {
        /// `ticks.csv`.
        file: PathBuf,
        /// The row's error.
        source: csv::Error,
    },
    /// The temporary MDF file could not be created.
    #[error(transparent)]
    Create(#[from] super::RecordError),
    /// The finished file could not be moved into place.
    #[error("{}: {source}", file.display())]
    Rename {
        /// `ticks.mf4`.
        file: PathBuf,
        /// What the rename said.
        source: std::io::Error,
    },
    /// The MDF writer failed.
    #[error("writing MDF 4 with mf4-rs: {0}")]
    Writer(#[source] mf4_rs::error::MdfError),
}

/// Write `out` (MDF 4) from the per-tick table `ticks_csv`, streaming it in chunks of
/// [`CHUNK_ROWS`] rows.
pub fn write_from_table(ticks_csv: &Path, out: &Path) -> Result<(), MdfError> {
    let table = |source| MdfError::Table {
        file: ticks_csv.to_path_buf(),
        source,
    };
    let mut f = File::open(ticks_csv).map_err(table)?;
    let len = whole_lines_len(&mut f).map_err(table)?;
    f.seek(SeekFrom::Start(0)).map_err(table)?;
    let mut rows = csv::Reader::from_reader(BufReader::new(f.take(len)));
    let rows = rows.deserialize::<TickRow>();
    let tmp = out.with_extension("mf4.tmp");
    let file = super::lines::create_new(&tmp)?;
    let written = write_rows(rows, file);
    match written {
        Ok(Ok(())) => std::fs::rename(&tmp, out).map_err(|source| MdfError::Rename {
            file: out.to_path_buf(),
            source,
        }),
        Ok(Err(source)) => {
            let _ = std::fs::remove_file(&tmp);
            Err(MdfError::Row {
                file: ticks_csv.to_path_buf(),
                source,
            })
        }
        Err(e) => {
            let _ = std::fs::remove_file(&tmp);
            Err(MdfError::Writer(e))
        }
    }
}

/// Write the rows; the outer error is the MDF writer's, the inner one the table's.
fn write_rows(
    rows: impl Iterator<Item = Result<TickRow, csv::Error>>,
    file: File,
) -> Result<Result<(), csv::Error>, mf4_rs::error::MdfError> {
    let mut w = MdfWriter::new_from_writer(std::io::BufWriter::with_capacity(1 << 20, file));
    w.init_mdf_file()?;
    let cg = w.add_channel_group(None, |_| {})?;
    w.set_channel_group_name(&cg, "plant")?;
    let f64_channel = |ch: &mut mf4_rs::blocks::channel_block::ChannelBlock, name: &str| {
        ch.data_type = DataType::FloatLE;
        ch.bit_count = 64;
        ch.name = Some(name.to_string());
    };
    // The unit: a text block linked from the channel block (link 7, at byte 72).
    let with_unit = |w: &mut MdfWriter, cn: &str, name: &str| {
        let u = channel_unit(name);
        if u.is_empty() {
            return Ok(());
        }
        let id = format!("tx_unit_{cn}");
        let bytes = mf4_rs::blocks::text_block::TextBlock::new(u).to_bytes()?;
        w.write_block_with_id(&bytes, &id)?;
        w.update_block_link(cn, 72, &id)
    };
    let time = w.add_channel(&cg, None, |ch| f64_channel(ch, "time_s"))?;
    w.set_time_channel(&time)?;
    with_unit(&mut w, &time, "time_s")?;
    let mut prev = time;
    for name in names() {
        prev = w.add_channel(&cg, Some(&prev), |ch| f64_channel(ch, name))?;
        with_unit(&mut w, &prev, name)?;
    }
    w.start_data_block_for_cg(&cg, 0)?;
    let mut columns: Vec<Vec<f64>> = vec![Vec::with_capacity(CHUNK_ROWS); TICK_COLUMNS.len()];
    let flush = |w: &mut MdfWriter, columns: &mut [Vec<f64>]| {
        if columns[0].is_empty() {
            return Ok(());
        }
        let slices: Vec<&[f64]> = columns.iter().map(|c| c.as_slice()).collect();
        w.write_columns_f64(&cg, &slices)?;
        columns.iter_mut().for_each(Vec::clear);
        Ok::<(), mf4_rs::error::MdfError>(())
    };
    for r in rows {
        let r = match r {
            Ok(r) => r,
            Err(e) => return Ok(Err(e)),
        };
        columns[0].push(r.time_s);
        for (c, v) in columns[1..].iter_mut().zip(values(&r)) {
            c.push(v);
        }
        if columns[0].len() >= CHUNK_ROWS {
            flush(&mut w, &mut columns)?;
        }
    }
    flush(&mut w, &mut columns)?;
    w.finish_data_block(&cg)?;
    w.finalize()?;
    Ok(Ok(()))
}
