"""Parameters of the perception pipeline (the ``perception`` node of the run config).

Every field has a default and a Hydra-friendly type; the names are part of the config
surface (``perception.voxel_size_m=0.003`` on the command line), so keep them stable.
Lengths are metres in the robot base frame, areas m^2, image sizes pixels.
"""

from __future__ import annotations

from dataclasses import dataclass

from dough_framework.validation import bounded, check_params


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
        dough. ``min_dough_height_m``: with depth, a fragment whose points never rise
        this high is flat (a printed shape, a stain) and not dough. ``voxel_size_m``:
        voxel grid (the original's 4 mm). Statistical outlier removal:
        ``outlier_neighbors`` neighbours, ``outlier_std_ratio`` sigmas (0 neighbours
        disables it). ``cloud_over_mask``: keep only points seen
        through the dough mask dilated by ``cloud_mask_margin_px``.
    Metrics
        ``iou_mode``: ``"metric"`` (top-view grid in base xy, ``iou_cell_m`` cells,
        ``iou_half_size_m`` around the target centre) or ``"pixel"`` (the paper's IoU
        in the image); ``Metrics.iou`` uses it, ``Metrics.iou_px`` is always pixels.
        ``chamfer_spacing_m``: sample spacing of the target disc for the Chamfer
        distance.
    """

    crop_min: list[float] = bounded(factory=lambda: [0.06, -0.145, -0.02], length=3)
    crop_max: list[float] = bounded(factory=lambda: [0.36, 0.20, 0.12], length=3)

    seg_min_chroma: float = bounded(12.0, ge=0.0)
    seg_min_saturation: float = bounded(0.52, ge=0.0, lt=1.0)
    seg_open_px: int = bounded(3, ge=0, le=64)
    seg_refine_px: int = bounded(3, ge=0, le=64)
    min_fragment_area_m2: float = bounded(2.5e-5, ge=0.0)

    plate_height_m: float = bounded(0.002, ge=0.0)
    min_dough_height_m: float = bounded(0.003, ge=0.0)
    voxel_size_m: float = bounded(0.004, gt=0.0, le=0.05)
    outlier_neighbors: int = bounded(20, ge=0, le=1000)
    outlier_std_ratio: float = bounded(2.0, gt=0.0)
    cloud_over_mask: bool = True
    cloud_mask_margin_px: int = bounded(4, ge=0, le=256)

    iou_mode: str = "metric"
    iou_cell_m: float = bounded(0.001, ge=1e-4, le=0.01)
    iou_half_size_m: float = bounded(0.15, gt=0.0, le=1.0)
    chamfer_spacing_m: float = bounded(0.004, ge=5e-4, le=0.05)

    def __post_init__(self) -> None:
        check_params(self, "perception.")
