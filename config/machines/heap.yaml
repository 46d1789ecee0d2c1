# HEAP (Menzi Muck M545) geometry for planning and control. Base frame: x forward,
# y left, z up, origin at the cabin's slewing axis on the ground. Footprints are flat
# [x0, y0, x1, y1, ...] polygons (vertices in order, not closed). Missing keys keep
# the defaults compiled into sylva::machine::MachineModel (these same values).
name: heap
# Path-planning footprint, 2.4 m wide (paper Sec. 9.2), 6.2 m long.
path_footprint_xy: [3.1, 1.2, -3.1, 1.2, -3.1, -1.2, 3.1, -1.2]
# Approach-pose footprint, 4.8 m at its widest so the cabin can turn (paper Sec. 8.2/9.2).
approach_footprint_xy: [3.1, 1.2, 1.4, 2.4, -1.4, 2.4, -3.1, 1.2, -3.1, -1.2, -1.4, -2.4, 1.4, -2.4, 3.1, -1.2]
arm_reach_m: 8.0            # paper Sec. 9.2 "reach of about 8 m"
arm_min_reach_m: 3.0        # boom cannot fold closer than the cabin front
arm_slab_width_m: 1.2       # arm slab width (0.9 m arm + margin), paper Sec. 8.2
arm_height_m: 1.5           # boom height above ground when grabbing
arm_retracted_reach_m: 2.4  # retracted arm ahead of the slewing axis
turning_radius_m: 8.3       # paper Sec. 8.2
length_m: 6.2
width_m: 2.4
height_m: 3.2
cabin_swing_radius_m: 2.0   # tail swing of the slewing cabin
cabin_bottom_height_m: 1.0
cabin_top_height_m: 3.2
