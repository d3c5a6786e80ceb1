//! The fit: phases A and B, weights, Levenberg–Marquardt (MODEL.md §9.2).

use super::*;

/// The noise the fit weights by (MODEL.md §9.2). A window's heading
/// residual is the difference of its two end headings' errors (σ_end =
/// `end`/speed each: the path tangent's noise, one over the tracked
/// point's speed) plus noise of its own (`window`: ticks, small slips).
/// Displacement residuals are independent, `displacement` per component:
/// the windows' own in phase A, the chains' in phase B (`chained`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Weights {
    pub(super) end: f64,
    pub(super) window: f64,
    pub(super) displacement: f64,
    /// Phase B: the displacements chained along the odometry's headings.
    pub(super) chained: bool,
}

impl Weights {
    /// The variance of one end heading of `w` (`k` 0 start, 1 end), rad².
    pub(super) fn end_var(&self, w: &Window, k: usize) -> f64 {
        (self.end / w.speed[k]).powi(2)
    }

    /// A window's heading residual's own variance, rad².
    pub(super) fn heading_var(&self, w: &Window) -> f64 {
        self.end_var(w, 0) + self.end_var(w, 1) + self.window * self.window
    }

    pub(super) fn close_to(&self, o: &Weights) -> bool {
        let near = |a: f64, b: f64| (a - b).abs() <= 0.02 * a.max(b);
        near(self.window.max(1e-4), o.window.max(1e-4)) && near(self.displacement, o.displacement)
    }
}

/// The solution: unknowns, their covariance (in the order of
/// [`Fit::pack`]), the weights and the windows kept.
pub(super) struct Solved {
    pub(super) u: Unknowns,
    pub(super) cov: DMatrix<f64>,
    pub(super) sigma: Weights,
    pub(super) keep: Vec<bool>,
    /// Each window's heading residual at phase A's solution (None: no
    /// truth).
    pub(super) heading: Vec<Option<f64>>,
    pub(super) converged: bool,
}

impl Fit<'_> {
    pub(super) fn pack(&self, u: &Unknowns) -> DVector<f64> {
        let mut v = vec![u.r_l, u.r_r, u.b];
        if self.free.marker {
            v.extend([u.marker.0, u.marker.1]);
        }
        if self.free.offset {
            v.push(u.offset);
        }
        DVector::from_vec(v)
    }

    pub(super) fn unpack(&self, v: &DVector<f64>) -> Unknowns {
        let mut u = self.nominal;
        (u.r_l, u.r_r, u.b) = (v[0], v[1], v[2]);
        let mut k = 3;
        if self.free.marker {
            u.marker = (v[3], v[4]);
            k = 5;
        }
        if self.free.offset {
            u.offset = v[k];
        }
        u
    }

    /// Raw residuals of every window at `u`.
    pub(super) fn raw(&self, u: &Unknowns) -> Vec<Option<(f64, [f64; 2])>> {
        self.windows
            .iter()
            .map(|w| window_residual(self.truth, w, u))
            .collect()
    }

    /// Phase A alternates weighted fits of the windows one by one (each
    /// window's heading and displacement residual independent), the
    /// weights re-estimated and slips set aside, until the windows kept
    /// settle: a slip moves its own windows only, so it is found robustly.
    /// Phase B fits the kept windows' displacements along chains (see
    /// [`Fit::chained`]) with the weights re-estimated until they settle:
    /// the heading no longer comes from the noisy path tangent but from the
    /// odometry itself, aligned once per chain.
    pub(super) fn solve(&self, opt: &Options) -> Result<Solved, CalibrationError> {
        let n = self.windows.len();
        let mut u = self.nominal;
        // Each window's residuals at `u`, computed once per fit (the
        // spread and the heading residuals both read them).
        let mut raw = self.raw(&u);
        let mut keep: Vec<bool> = raw.iter().map(Option::is_some).collect();
        let mut sigma = self.spread(&raw, &u, &keep, false);
        let mut converged = false;
        // The heading residuals the windows set aside are judged by: at
        // phase A's solution.
        let mut judged = None;
        // (Phase B only where the truth has no heading of its own.)
        let phases: &[bool] = if self.truth.track.theta.is_some() {
            &[false]
        } else {
            &[false, true]
        };
        // Phase A starts robust: Huber's weights on each window (slips
        // weigh less and less), so that no slip skews the fit that decides
        // which windows to set aside.
        // The first fits hold the clock offset where the speeds put it: far
        // from the robot, the tangent headings' residuals would otherwise
        // pull it into a false minimum.
        let mut robust = vec![1.0; n];
        for round in 0..10 {
            let kept: Vec<usize> = (0..n).filter(|j| keep[*j]).collect();
            let weights: Vec<f64> = kept.iter().map(|j| robust[*j]).collect();
            let held = Fit {
                free: Free {
                    offset: false,
                    ..self.free
                },
                nominal: Unknowns {
                    offset: u.offset,
                    ..self.nominal
                },
                ..*self
            };
            let fit = if round < 3 { &held } else { self };
            let problem = Problem {
                fit,
                keep: &keep,
                robust: Some(&weights),
                sigma,
                x: fit.pack(&u),
            };
            let (done, _) = levenberg_marquardt::LevenbergMarquardt::new().minimize(problem);
            u = fit.unpack(&done.x);
            raw = self.raw(&u);
            sigma = self.spread(&raw, &u, &keep, false);
            let next: Vec<f64> = (0..n)
                .map(|j| match raw[j] {
                    Some((h, _)) => {
                        let z = h.abs() / sigma.heading_var(&self.windows[j]).sqrt();
                        (HUBER / z).min(1.0)
                    }
                    None => 0.0,
                })
                .collect();
            let moved = next
                .iter()
                .zip(&robust)
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f64::max);
            robust = next;
            if moved < 1e-3 && round >= 3 {
                break;
            }
        }
        keep = self.consistent(&headings(&raw), &sigma, opt.reject_sigma);
        for &chained in phases {
            if chained {
                judged = Some(headings(&raw));
            }
            for _ in 0..8 {
                let problem = Problem {
                    fit: self,
                    keep: &keep,
                    robust: None,
                    sigma: Weights { chained, ..sigma },
                    x: self.pack(&u),
                };
                let (done, report) =
                    levenberg_marquardt::LevenbergMarquardt::new().minimize(problem);
                converged = report.termination.was_successful();
                u = self.unpack(&done.x);
                raw = self.raw(&u);
                let next_sigma = self.spread(&raw, &u, &keep, chained);
                let next_keep = if chained {
                    keep.clone()
                } else {
                    self.consistent(&headings(&raw), &next_sigma, opt.reject_sigma)
                };
                let settled = next_keep == keep && next_sigma.close_to(&sigma);
                sigma = next_sigma;
                if settled {
                    break;
                }
                keep = next_keep;
                let kept = keep.iter().filter(|k| **k).count();
                if kept < 4 {
                    return Err(CalibrationError::TooFew {
                        what: "consistent windows",
                        got: kept,
                        needed: 4,
                    });
                }
            }
        }
        // The covariance at the solution with the final weights; each chain
        // took one degree of freedom (its heading).
        let problem = Problem {
            fit: self,
            keep: &keep,
            robust: None,
            sigma,
            x: self.pack(&u),
        };
        let chains = if sigma.chained {
            self.chains(&keep).len()
        } else {
            0
        };
        let cov = problem
            .covariance(chains)
            .ok_or_else(|| CalibrationError::Unobservable {
                remedies: Vec::new(),
                what: "the wheel radii and baseline",
                why: "the fit's information matrix is singular: the log does not excite them"
                    .into(),
            })?;
        Ok(Solved {
            u,
            cov,
            sigma,
            heading: judged.unwrap_or_else(|| headings(&raw)),
            keep,
            converged,
        })
    }

    /// The kept windows in chains: runs of contiguous windows (each starts
    /// where the one before ended) of at most [`CHAIN`] seconds.
    pub(super) fn chains(&self, keep: &[bool]) -> Vec<Vec<usize>> {
        let mut out: Vec<Vec<usize>> = Vec::new();
        let mut last: Option<(f64, f64)> = None; // chain start, last end
        for (j, w) in self.windows.iter().enumerate().filter(|(j, _)| keep[*j]) {
            match (last, out.last_mut()) {
                (Some((start, end)), Some(chain)) if end == w.t0 && w.t1 - start <= CHAIN => {
                    chain.push(j);
                    last = Some((start, w.t1));
                }
                _ => {
                    out.push(vec![j]);
                    last = Some((w.t0, w.t1));
                }
            }
        }
        out
    }

    /// The chained displacement residuals at `u` (world frame, m), with
    /// their windows: along a chain the odometry's own headings rotate each
    /// window's predicted displacement (MODEL.md §9.6), and one heading per
    /// chain, the best in closed form (the angle that aligns the predicted
    /// displacements with the truth's, Procrustes in the plane), places
    /// the chain. `None` where the truth does not reach.
    pub(super) fn chained(&self, u: &Unknowns, keep: &[bool]) -> Option<Vec<(usize, [f64; 2])>> {
        let mut out = Vec::with_capacity(self.windows.len());
        for chain in self.chains(keep) {
            let mut pairs = Vec::with_capacity(chain.len());
            let mut theta = 0.0f64;
            for &j in &chain {
                let w = &self.windows[j];
                let (dx, dy, dth) = window_odometry(w, u);
                let (s, c) = dth.sin_cos();
                let (px, py) = u.marker;
                let pred = (dx + c * px - s * py - px, dy + s * px + c * py - py);
                let (s, c) = theta.sin_cos();
                let p = (c * pred.0 - s * pred.1, s * pred.0 + c * pred.1);
                let q0 = self.truth.position(w.t0 + u.offset)?;
                let q1 = self.truth.position(w.t1 + u.offset)?;
                pairs.push((j, p, (q1.0 - q0.0, q1.1 - q0.1)));
                theta += dth;
            }
            let (mut dot, mut cross) = (0.0f64, 0.0f64);
            for (_, p, q) in &pairs {
                dot += p.0 * q.0 + p.1 * q.1;
                cross += p.0 * q.1 - p.1 * q.0;
            }
            let (s, c) = cross.atan2(dot).sin_cos();
            for (j, p, q) in pairs {
                out.push((j, [q.0 - (c * p.0 - s * p.1), q.1 - (s * p.0 + c * p.1)]));
            }
        }
        Some(out)
    }

    /// The windows whose heading residual is within `reject` σ of its own
    /// spread; and beside each one beyond, the neighbours that lean the
    /// same way by more than half that (a slip straddles window ends).
    pub(super) fn consistent(
        &self,
        heading: &[Option<f64>],
        sigma: &Weights,
        reject: f64,
    ) -> Vec<bool> {
        let z: Vec<Option<f64>> = heading
            .iter()
            .zip(self.windows)
            .map(|(h, w)| h.map(|h| h / sigma.heading_var(w).sqrt()))
            .collect();
        let mut keep: Vec<bool> = z
            .iter()
            .map(|z| z.is_some_and(|z| z.abs() <= reject))
            .collect();
        let touches = |a: &Window, b: &Window| a.t1 == b.t0 || b.t1 == a.t0;
        for j in 0..z.len() {
            let Some(zj) = z[j].filter(|z| z.abs() > reject) else {
                continue;
            };
            for k in [j.wrapping_sub(1), j + 1] {
                if let (Some(Some(zk)), Some(wk)) = (z.get(k), self.windows.get(k))
                    && touches(wk, &self.windows[j])
                    && zk * zj > 0.0
                    && zk.abs() > 0.5 * reject
                {
                    keep[k] = false;
                }
            }
        }
        keep
    }

    /// The noise of the kept windows' residuals `raw` at `u` (see [`Weights`]):
    /// each group's robust spread; of a window's heading residual, what the
    /// ends' noise (from the track's jitter) does not explain is the
    /// window's own. The displacement residuals are the windows' own in
    /// phase A, the chains' in phase B (`chained`). Floors (0.1 mrad,
    /// 10 µm) keep noise-free logs finite.
    pub(super) fn spread(
        &self,
        raw: &[Option<(f64, [f64; 2])>],
        u: &Unknowns,
        keep: &[bool],
        chained: bool,
    ) -> Weights {
        let (mut h, mut d, mut ends) = (Vec::new(), Vec::new(), Vec::new());
        // Without the truth's headings, an end heading is the tangent less
        // the marker's angle, which the wheel rates' noise moves too: by
        // |p|·σ_ω across the marker's velocity.
        let end = if self.truth.track.theta.is_some() {
            self.truth.noise
        } else {
            let omega_noise = 2f64.sqrt() * 0.5 * (u.r_l + u.r_r) * self.rate_noise / u.b;
            self.truth
                .noise
                .hypot(u.marker.0.hypot(u.marker.1) * omega_noise)
        };
        let probe = Weights {
            end,
            window: 0.0,
            displacement: 0.0,
            chained,
        };
        for ((r, k), w) in raw.iter().zip(keep).zip(self.windows) {
            if let (Some((rh, rd)), true) = (r, k) {
                h.push(*rh);
                if !chained {
                    d.extend(rd);
                }
                ends.push(probe.heading_var(w));
            }
        }
        if chained {
            d = self
                .chained(u, keep)
                .unwrap_or_default()
                .iter()
                .flat_map(|(_, r)| *r)
                .collect();
        }
        let total = robust_sigma(&h);
        ends.sort_by(f64::total_cmp);
        let typical_ends = ends.get(ends.len() / 2).copied().unwrap_or(0.0);
        Weights {
            end,
            window: (total * total - typical_ends).max(1e-8).sqrt(),
            displacement: robust_sigma(&d).max(1e-5),
            chained,
        }
    }
}

/// One weighted fit for Levenberg–Marquardt.
pub(super) struct Problem<'a> {
    pub(super) fit: &'a Fit<'a>,
    pub(super) keep: &'a [bool],
    /// Each window's robust weight (Huber's, phase A's first fits), or all
    /// 1.
    pub(super) robust: Option<&'a [f64]>,
    pub(super) sigma: Weights,
    pub(super) x: DVector<f64>,
}

/// The group of the prior's rows: each is a residual of its own.
const NO_WINDOW: usize = usize::MAX;

impl Problem<'_> {
    /// The estimates' covariance at the solution (MODEL.md §9.2 item 7):
    /// the model's, s²(JᵀJ)⁻¹ with one degree of freedom taken off per
    /// chain, each parameter's variance raised to what the residuals
    /// themselves show where that is larger. That is a sandwich
    /// (JᵀJ)⁻¹ M (JᵀJ)⁻¹ whose M sums each window's score J_wᵀ r_w squared
    /// and the products of touching windows' scores: an end shared by two
    /// windows moves both of their residuals (a timing error there, in
    /// opposite directions), which independent residuals would not show.
    /// The model's correlations are kept. `None` where JᵀJ is singular.
    pub(super) fn covariance(&self, chains: usize) -> Option<DMatrix<f64>> {
        use levenberg_marquardt::LeastSquaresProblem;
        let mut groups = Vec::new();
        let r = self.rows(&self.x, Some(&mut groups))?;
        let j = self.jacobian()?;
        let (n, p) = j.shape();
        let dof = (n as f64 - p as f64 - chains as f64).max(1.0);
        let bread = (j.transpose() * &j).try_inverse()?;
        let model = &bread * (r.norm_squared() / dof);
        let windows = self.fit.windows;
        let mut meat = DMatrix::<f64>::zeros(p, p);
        let mut scores = DMatrix::<f64>::zeros(windows.len(), p);
        for (row, &g) in groups.iter().enumerate() {
            let s = j.row(row) * r[row];
            if g == NO_WINDOW {
                meat += s.transpose() * &s;
            } else {
                let mut score = scores.row_mut(g);
                score += s;
            }
        }
        for a in 0..windows.len() {
            let sa = scores.row(a);
            meat += sa.transpose() * sa;
            if a + 1 < windows.len() && windows[a].t1 == windows[a + 1].t0 {
                let cross = sa.transpose() * scores.row(a + 1);
                meat += &cross + cross.transpose();
            }
        }
        let robust = &bread * meat * &bread * (n as f64 / dof);
        let scale: Vec<f64> = (0..p)
            .map(|k| (robust[(k, k)].max(0.0) / model[(k, k)]).sqrt().max(1.0))
            .collect();
        Some(DMatrix::from_fn(p, p, |a, b| {
            model[(a, b)] * scale[a] * scale[b]
        }))
    }

    pub(super) fn residuals_at(&self, x: &DVector<f64>) -> Option<DVector<f64>> {
        self.rows(x, None)
    }

    /// The residuals at `x`; with `groups`, each row's window beside it
    /// (`NO_WINDOW` for the prior's rows).
    fn rows(&self, x: &DVector<f64>, mut groups: Option<&mut Vec<usize>>) -> Option<DVector<f64>> {
        let mut group = |j: usize, rows: usize| {
            if let Some(g) = groups.as_deref_mut() {
                g.extend(std::iter::repeat_n(j, rows));
            }
        };
        let u = self.fit.unpack(x);
        if !(u.r_l > 0.0 && u.r_r > 0.0 && u.b > 0.0) {
            return None;
        }
        let mut out = Vec::with_capacity(3 * self.fit.windows.len() + 5);
        let sigma = &self.sigma;
        let kept = (self.fit.windows.iter().enumerate())
            .zip(self.keep)
            .filter(|(_, k)| **k);
        if sigma.chained {
            for (j, d) in self.fit.chained(&u, self.keep)? {
                out.extend(d.map(|d| d / sigma.displacement));
                group(j, 2);
            }
            // With the truth's own headings, their changes too.
            if self.fit.truth.track.theta.is_some() {
                for ((j, w), _) in kept {
                    let (h, _) = window_residual(self.fit.truth, w, &u)?;
                    out.push(h / sigma.heading_var(w).sqrt());
                    group(j, 1);
                }
            }
        } else {
            for (i, ((j, w), _)) in kept.enumerate() {
                let (h, d) = window_residual(self.fit.truth, w, &u)?;
                let r = self.robust.map_or(1.0, |r| r[i].sqrt());
                out.push(r * h / sigma.heading_var(w).sqrt());
                out.extend(d.map(|d| r * d / sigma.displacement));
                group(j, 3);
            }
        }
        // The prior from the nominal robot.
        let data = out.len();
        let n = &self.fit.nominal;
        out.push((u.r_l - n.r_l) / (PRIOR.0 * n.r_l));
        out.push((u.r_r - n.r_r) / (PRIOR.0 * n.r_r));
        out.push((u.b - n.b) / (PRIOR.1 * n.b));
        if self.fit.free.marker {
            out.push(u.marker.0 / PRIOR.2);
            out.push(u.marker.1 / PRIOR.2);
        }
        group(NO_WINDOW, out.len() - data);
        Some(DVector::from_vec(out))
    }
}

impl levenberg_marquardt::LeastSquaresProblem<f64, Dyn, Dyn> for Problem<'_> {
    type ResidualStorage = Owned<f64, Dyn>;
    type JacobianStorage = Owned<f64, Dyn, Dyn>;
    type ParameterStorage = Owned<f64, Dyn>;

    fn set_params(&mut self, x: &DVector<f64>) {
        self.x.copy_from(x);
    }

    fn params(&self) -> DVector<f64> {
        self.x.clone()
    }

    fn residuals(&self) -> Option<DVector<f64>> {
        self.residuals_at(&self.x)
    }

    fn jacobian(&self) -> Option<DMatrix<f64>> {
        // Central differences; steps by scale: radii and baseline 10⁻⁶
        // relative, the marker 10 µm, the offset 0.1 ms.
        let offset_at = if self.fit.free.marker { 5 } else { 3 };
        let steps: Vec<f64> = (0..self.x.len())
            .map(|k| match k {
                0..3 => 1e-6 * self.x[k],
                k if k == offset_at => 1e-4,
                _ => 1e-5,
            })
            .collect();
        let mut columns = Vec::with_capacity(self.x.len());
        for (k, h) in steps.iter().enumerate() {
            let mut hi = self.x.clone();
            let mut lo = self.x.clone();
            hi[k] += h;
            lo[k] -= h;
            columns.push((self.residuals_at(&hi)? - self.residuals_at(&lo)?) / (2.0 * h));
        }
        Some(DMatrix::from_columns(&columns))
    }
}

/// Each window's heading residual of `raw` (None where the truth gives
/// none).
fn headings(raw: &[Option<(f64, [f64; 2])>]) -> Vec<Option<f64>> {
    raw.iter().map(|r| r.map(|r| r.0)).collect()
}
