//! The per-sample CSV of one run: a header and one row per sample k = 0..=N.
//!
//! Numbers are written with Rust's shortest round-trip formatting, so a reader gets back the
//! exact f64 the simulator produced.

use std::fs::File;
use std::io::{self, BufWriter, Write};
use std::path::Path;

use hsc_control::{Sample, SimResult};

/// The header, exactly as the issue specifies (paper symbols, SI units: rad, s, N·m).
pub const HEADER: &str =
    "k,t,B_A,K_A,B_H,K_H,theta_H,theta_A,theta_S,omega_S,tau_H,tau_A,d,Gamma_B,Gamma_K";

fn row(s: &Sample) -> [f64; 14] {
    [
        s.t_s,
        s.b_a,
        s.k_a,
        s.b_h,
        s.k_h,
        s.theta_h_rad,
        s.theta_a_rad,
        s.theta_s_rad,
        s.omega_s_rad_s,
        s.tau_h_nm,
        s.tau_a_nm,
        s.d_nm,
        s.gamma_b,
        s.gamma_k,
    ]
}

/// Write `result` as CSV to any writer.
pub fn write_csv(out: &mut impl Write, result: &SimResult) -> io::Result<()> {
    writeln!(out, "{HEADER}")?;
    for s in &result.samples {
        write!(out, "{}", s.k)?;
        for v in row(s) {
            write!(out, ",{v}")?;
        }
        writeln!(out)?;
    }
    Ok(())
}

/// Write `result` to `path` (created or truncated).
pub fn write_csv_file(path: &Path, result: &SimResult) -> io::Result<()> {
    let mut out = BufWriter::new(File::create(path)?);
    write_csv(&mut out, result)?;
    out.flush()
}

#[cfg(test)]
mod tests {
    use super::*;
    use hsc_control::{SimOptions, paper_run, simulate};

    #[test]
    fn header_and_rows_round_trip() {
        let sc = paper_run("fig3_eps0.1").unwrap();
        let r = simulate(&sc, &SimOptions::default()).unwrap();
        let mut buf = Vec::new();
        write_csv(&mut buf, &r).unwrap();
        let text = String::from_utf8(buf).unwrap();
        let lines: Vec<&str> = text.lines().collect();
        assert_eq!(lines[0], HEADER);
        assert_eq!(lines.len(), 302);
        let cols = HEADER.split(',').count();
        for (i, line) in lines[1..].iter().enumerate() {
            let fields: Vec<&str> = line.split(',').collect();
            assert_eq!(fields.len(), cols, "row {i}");
            assert_eq!(fields[0], i.to_string());
        }
        // Row 150 reads back bit-exact.
        let f: Vec<f64> = lines[151].split(',').map(|x| x.parse().unwrap()).collect();
        let s = &r.samples[150];
        assert_eq!(f[3], s.k_a);
        assert_eq!(f[8], s.theta_s_rad);
        assert_eq!(f[14], s.gamma_k);
    }
}
