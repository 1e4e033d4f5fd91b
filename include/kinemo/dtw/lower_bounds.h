// Lower bounds of the DTW distance for nearest-neighbour search (Keogh & Ratanamahatana,
// "Exact indexing of dynamic time warping", KAIS 2005; Kim et al. 2001; multivariate
// LB_Keogh as in Rakthanmanon et al. KDD 2012 / Shokoohi-Yekta et al. 2017, "LB_MV").
// Every bound is <= Dtw(a, b, options).distance for the same options (tests check this on
// random inputs), for every local distance, weights and window, and for n != m.
#pragma once

#include <Eigen/Core>

#include "kinemo/dtw/dtw.h"

namespace kinemo::dtw {

// LB_Kim (first/last frame): every path contains (0, 0) and (n-1, m-1), so
// u(0, 0) + u(n-1, m-1) (once when they are the same cell) bounds the distance.
double LbKim(const SequenceRef& a, const SequenceRef& b, const DtwOptions& options = {});

// The envelope of `candidate` as seen by the rows of a window: row i of lower/upper is the
// per-dimension min/max of candidate frames window.row_begin[i]..row_end[i] (rows =
// window.rows, cols = d). For a Sakoe-Chiba window of radius r and n == m this is
// Keogh's envelope U_i = max(c_{i-r..i+r}), L_i = min(...). Computed with Lemire's
// streaming min/max in O((n + m) d).
struct Envelope {
  Eigen::MatrixXd lower;
  Eigen::MatrixXd upper;
};
Envelope ComputeEnvelope(const SequenceRef& candidate, const WarpingWindow& window);

// LB_Keogh: each row i of the DP holds at least one path cell (i, j) with j in the row's
// window range, and u(a_i, c_j) >= the (weighted) distance of a_i to the box [L_i, U_i],
// so the sum over i of those box distances bounds the DTW distance. `envelope` must be
// ComputeEnvelope(candidate, ComputeWindow(a.rows(), candidate.rows(), options)).
double LbKeogh(const SequenceRef& a, const Envelope& envelope, const DtwOptions& options = {});

// max(LB_Keogh(a, env(b)), LB_Keogh(b, env(a))), both directions (computes envelopes).
double LbKeoghSymmetric(const SequenceRef& a, const SequenceRef& b, const DtwOptions& options = {});

}  // namespace kinemo::dtw
