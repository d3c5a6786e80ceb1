//! Estimates written as CSV on a thread of their own: the job's thread
//! reads, parses and integrates; this one formats the numbers and writes,
//! so the two halves of `duckiebot odometry` run on two cores. The bytes
//! are those of [`CsvOut`]'s [`PoseSink`] rows.

use crate::csvout::CsvOut;
use crate::output::Worker;
use crate::pipeline::PoseSink;
use crate::time::Stamp;
use duckiebot::{Covariance3, OdometrySample};
use std::io::{self, Write};
use std::sync::mpsc::Receiver;

/// Rows handed over at a time.
const BLOCK: usize = 4096;

/// One estimate, as it will be written.
#[derive(Clone, Copy)]
struct Row {
    t: Stamp,
    sample: OdometrySample,
    covariance: Option<Covariance3>,
    /// A gyro-aided estimate's bias (rad/s) and slip flag.
    gyro: Option<(f64, bool)>,
}

/// A [`PoseSink`] that formats and writes on its own thread; see the
/// module. [`PoseWriter::finish`] waits for every row.
pub struct PoseWriter<W: Write + Send + 'static> {
    block: Vec<Row>,
    worker: Worker<Vec<Row>, W>,
}

impl<W: Write + Send + 'static> PoseWriter<W> {
    /// Starts writing `header` and then the rows into `inner`.
    pub fn new(inner: W, header: &str) -> Self {
        let header = header.to_owned();
        Self {
            block: Vec::with_capacity(BLOCK),
            worker: Worker::spawn(4, move |rx| write_rows(inner, &header, rx)),
        }
    }

    /// Hands the rows gathered so far to the thread.
    fn send(&mut self) -> io::Result<()> {
        let block = std::mem::replace(&mut self.block, Vec::with_capacity(BLOCK));
        self.worker.send(block)
    }

    /// Writes the rest, waits for the thread and returns the writer.
    pub fn finish(mut self) -> io::Result<W> {
        if !self.block.is_empty() {
            self.send()?;
        }
        self.worker.finish()
    }
}

/// The thread: every block's rows through [`CsvOut`], then a flush.
fn write_rows<W: Write>(inner: W, header: &str, rx: Receiver<Vec<Row>>) -> io::Result<W> {
    let mut csv = CsvOut::new(inner, header)?;
    for block in rx {
        for r in &block {
            match (r.gyro, r.covariance) {
                (Some((bias, slip)), Some(covariance)) => {
                    let f = duckiebot::FusedSample {
                        t: r.sample.t,
                        pose: r.sample.pose,
                        covariance,
                        bias: (bias, 0.0),
                        slip,
                        slip_turn: 0.0,
                    };
                    csv.fused_row(r.t, &f)?
                }
                _ => csv.pose(r.t, &r.sample, r.covariance)?,
            }
        }
    }
    csv.finish()
}

impl<W: Write + Send + 'static> PoseSink for PoseWriter<W> {
    #[inline]
    fn pose(
        &mut self,
        t: Stamp,
        sample: &OdometrySample,
        covariance: Option<Covariance3>,
    ) -> io::Result<()> {
        self.push(Row {
            t,
            sample: *sample,
            covariance,
            gyro: None,
        })
    }

    fn fused(&mut self, t: Stamp, s: &duckiebot::FusedSample) -> io::Result<()> {
        self.push(Row {
            t,
            sample: OdometrySample {
                t: s.t,
                pose: s.pose,
            },
            covariance: Some(s.covariance),
            gyro: Some((s.bias.0, s.slip)),
        })
    }
}

impl<W: Write + Send + 'static> PoseWriter<W> {
    fn push(&mut self, row: Row) -> io::Result<()> {
        self.block.push(row);
        if self.block.len() >= BLOCK {
            self.send()?;
        }
        Ok(())
    }
}
