"""Parameters of the perception pipeline (the ``perception`` node of the run config).

Every field has a default and a Hydra-friendly type; the names are part of the config
surface (``perception.voxel_size_m=0.003`` on the command line), so keep them stable.
Lengths are metres in the robot base frame, areas m^2, image sizes pixels.
"""

from __future__ import annotations

from dataclasses import dataclass, field


@dataclass
class PerceptionParams:
    """How a frame becomes an Observation and how it is scored against the target.

    Workspace crop
        ``crop_min`` / ``crop_max``: the base-frame box ``[x, y, z]`` that holds the
        plate. Pixels whose plate-plane point lies outside its xy rectangle are ignored
        by segmentation and target detection; cloud points outside the box are dropped.
        The default fits the original rig (target centre at (0.172, 0.006) m) and
        leaves out what lies beside the plate.
    Segmentation (``seg_*``)
        A pixel is dough when its CIE-Lab chroma ``C* >= seg_min_chroma`` and its
        saturation ``C* / sqrt(C*^2 + L*^2) >= seg_min_saturation`` (white sheet,
        shadows, black ink and pale prints fail the second test). The mask is opened
        with a ``seg_open_px`` square, refined to the half-way colour between sheet
        and dough within ``seg_refine_px`` of the strict mask (0 disables it); holes
        are filled. Fragments smaller than ``min_fragment_area_m2`` are dropped.
    Cloud
        ``plate_height_m``: points lower than this above the plate are plate, not
        dough. ``voxel_size_m``: voxel grid (the original's 4 mm). Statistical outlier
        removal: ``outlier_neighbors`` neighbours, ``outlier_std_ratio`` sigmas
        (0 neighbours disables it). ``cloud_over_mask``: keep only points seen
        through the dough mask dilated by ``cloud_mask_margin_px``.
    Metrics
        ``iou_mode``: ``"metric"`` (top-view grid in base xy, ``iou_cell_m`` cells,
        ``iou_half_size_m`` around the target centre) or ``"pixel"`` (the paper's IoU
        in the image); ``Metrics.iou`` uses it, ``Metrics.iou_px`` is always pixels.
        ``chamfer_spacing_m``: sample spacing of the target disc for the Chamfer
        distance.
    """

    crop_min: list[float] = field(default_factory=lambda: [0.06, -0.145, -0.02])
    crop_max: list[float] = field(default_factory=lambda: [0.36, 0.20, 0.12])

    seg_min_chroma: float = 12.0
    seg_min_saturation: float = 0.52
    seg_open_px: int = 3
    seg_refine_px: int = 3
    min_fragment_area_m2: float = 2.5e-5

    plate_height_m: float = 0.002
    voxel_size_m: float = 0.004
    outlier_neighbors: int = 20
    outlier_std_ratio: float = 2.0
    cloud_over_mask: bool = True
    cloud_mask_margin_px: int = 4

    iou_mode: str = "metric"
    iou_cell_m: float = 0.001
    iou_half_size_m: float = 0.15
    chamfer_spacing_m: float = 0.004
