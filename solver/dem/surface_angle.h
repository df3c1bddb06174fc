#pragma once
// The free surface's slope of a bed across a horizontal axis: the dynamic angle of repose of a
// rotating drum (the axis its turning axis), or the slope of a heap's flank.
//
// Method (ours): the spheres are seen along the axis; the horizontal direction across it,
// h = axis × up (up against gravity), is cut into bins one mean sphere diameter wide over the
// spheres' extent; in each bin the surface is the highest sphere top (centre + radius), at that
// sphere's own place across the axis (a stone in flight counts as surface too: measure a drum
// where its bed rolls, not where it is thrown). The
// outer fifth of the bins on either side is left out (there the surface curls against the drum's
// wall or the heap's toe), and a straight line z = a + b s is fitted to the rest by least
// squares: the angle is atan |b|. It needs three bins at least.
#include "solver/dem/system.h"

namespace bedtwin::dem {

struct SurfaceAngle {
  bool ok = false;       // three bins or more to fit
  double angle_deg = 0;  // atan |slope|, degrees
  double slope = 0;      // dz/ds along h (its sign says which way the surface falls)
  int bins = 0;          // bins fitted
  double rms_m = 0;      // root-mean-square distance of the bins' tops from the line
};

// `axis` need not be unit; it must not be parallel to gravity.
SurfaceAngle free_surface_angle(const DemSystem& sys, const Vec3& axis);

}  // namespace bedtwin::dem
