"""How much of the sphere a set of directions covers.

References
----------
.. [1] MotionCal (PJRC), quality.c: 100 regions of equal area, the gap error over them (empty 1,
   one sample 0.2, two samples 0.01) and the wobble.
.. [2] ArduPilot CompassCalibrator: coverage as 80 sections of a subdivided icosahedron.
"""

from functools import cache

import numpy as np
from numpy.typing import NDArray

from tumblecal.algorithms.ellipsoid import MAX_CENTRE_ERROR, parameter_std_errors, sphere_fit
from tumblecal.algorithms.errors import DegenerateDataError
from tumblecal.algorithms.thinned import ThinnedRows

# MotionCal's 100 regions of equal area [1]: a cap above z = 0.98 (latitude 78.5 deg), 15 regions
# of longitude down to z = 0.68 (42.8 deg), 34 down to the equator, and the same below it
CAP_Z, TROPIC_Z = 0.98, 0.68
TEMPERATE_REGIONS, TROPIC_REGIONS = 15, 34
GAP_PENALTY = {0: 1.0, 1: 0.2, 2: 0.01}
LOOKUP_BANDS = 128
SECTIONS = 80


def row_norms(vectors: NDArray[np.float64]) -> NDArray[np.float64]:
    """Euclidean norm of each row (n, d) -> (n,); a single pass, unlike np.linalg.norm's three."""
    return np.sqrt(np.einsum("ij,ij->i", vectors, vectors))


def unit_directions(vectors: NDArray[np.float64]) -> NDArray[np.float64]:
    """(n, 3) vectors -> (n, 3) unit vectors (zero vectors are dropped)."""
    norms = row_norms(vectors)
    if norms.all():
        return vectors / norms[:, None]
    keep = norms > 0
    return vectors[keep] / norms[keep, None]


# a grid whose cells know their region: 100 bands of z (its edges fall on the regions' at 0.98,
# 0.68 and 0) by 510 sectors of longitude (the regions' 15 and 34 both divide it)
REGION_GRID_BANDS, REGION_GRID_SECTORS = 100, 510


@cache
def _region_lookup() -> NDArray[np.intp]:
    """The region of each grid cell (band from the north down, sector from longitude -180)."""
    z = 1 - (np.arange(REGION_GRID_BANDS) + 0.5) * 2 / REGION_GRID_BANDS
    fraction = (np.arange(REGION_GRID_SECTORS) + 0.5) / REGION_GRID_SECTORS  # of the turn

    def sector(regions: int) -> NDArray[np.intp]:
        return (fraction * regions).astype(np.intp)

    lookup = np.empty((REGION_GRID_BANDS, REGION_GRID_SECTORS), dtype=np.intp)
    for band, height in enumerate(z):
        if abs(height) > CAP_Z:
            lookup[band] = 0 if height > 0 else 99
        elif abs(height) > TROPIC_Z:
            lookup[band] = (1 if height > 0 else 84) + sector(TEMPERATE_REGIONS)
        else:
            lookup[band] = (16 if height > 0 else 50) + sector(TROPIC_REGIONS)
    return lookup.ravel()


def region_of(directions: NDArray[np.float64]) -> NDArray[np.intp]:
    """MotionCal's region [1] of each direction (n, 3) -> (n,): 0 the north cap, 1..15 north
    temperate, 16..49 north tropic, 50..83 south tropic, 84..98 south temperate, 99 the south cap,
    each band's regions counted from longitude -180 deg (its atan2(y, x) + pi). Directions need
    not be unit vectors."""
    z = directions[:, 2] / np.maximum(row_norms(directions), 1e-300)
    band = np.clip(((1 - z) * (REGION_GRID_BANDS / 2)).astype(np.intp), 0, REGION_GRID_BANDS - 1)
    turn = np.arctan2(directions[:, 1], directions[:, 0]) / (2 * np.pi) + 0.5
    sector = np.minimum((turn * REGION_GRID_SECTORS).astype(np.intp), REGION_GRID_SECTORS - 1)
    return _region_lookup()[band * REGION_GRID_SECTORS + sector]


@cache
def region_centres() -> NDArray[np.float64]:
    """(100, 3) unit vectors MotionCal holds each region's samples against [1]: the poles for the
    caps, else the middle of the region's latitudes and longitudes."""
    temperate = (np.arcsin(CAP_Z) + np.arcsin(TROPIC_Z)) / 2
    tropic = np.arcsin(TROPIC_Z) / 2

    def ring(latitude: float, regions: int) -> NDArray[np.float64]:
        longitude = (np.arange(regions) + 0.5) * 2 * np.pi / regions - np.pi
        return np.column_stack(
            [
                np.cos(latitude) * np.cos(longitude),
                np.cos(latitude) * np.sin(longitude),
                np.full(regions, np.sin(latitude)),
            ]
        )

    return np.vstack(
        [
            [[0.0, 0.0, 1.0]],
            ring(temperate, TEMPERATE_REGIONS),
            ring(tropic, TROPIC_REGIONS),
            ring(-tropic, TROPIC_REGIONS),
            ring(-temperate, TEMPERATE_REGIONS),
            [[0.0, 0.0, -1.0]],
        ]
    )


def _gap_error(counts: NDArray[np.intp]) -> float:
    return float(sum(GAP_PENALTY.get(int(c), 0.0) for c in counts))


def gap_error_pct(directions: NDArray[np.float64]) -> float:
    """MotionCal's gap error [1], 0 (every region well visited) to 100 (no samples), in %."""
    return _gap_error(np.bincount(region_of(directions), minlength=100))


def motioncal_quality(corrected: NDArray[np.float64]) -> dict[str, float]:
    """MotionCal's three numbers [1] of corrected samples (n, 3), each in %:

    - `gap_error_pct`, as `gap_error_pct`;
    - `magnitude_variance_pct`, the spread of the norms about their own mean (the scale aside);
    - `wobble_pct`, the mean over the visited regions of each one's mean sample less its centre
      at the mean radius, in % of that radius. A residual offset o moves each region's mean by
      about (o . c) c, c its centre (the samples sort into regions by their shifted directions):
      a full tumble reads a third of |o|. It also grows where regions are missing, as their
      centres no longer cancel. (MotionCal's own table sets the southern temperate centres 8
      regions round from their regions, counting their longitudes from region 1; here each is
      its region's own.)
    """
    norms = row_norms(corrected)
    radius = float(norms.mean())
    region = region_of(corrected)
    counts = np.bincount(region, minlength=100)
    visited = counts > 0
    sums = np.stack([np.bincount(region, corrected[:, k], minlength=100) for k in range(3)], 1)
    means = sums[visited] / counts[visited, None]
    offset = np.mean(means - radius * region_centres()[visited], axis=0)
    return {
        "gap_error_pct": _gap_error(counts),
        "magnitude_variance_pct": float(100 * norms.std() / radius),
        "wobble_pct": float(100 * np.linalg.norm(offset) / radius),
    }


@cache
def section_centres() -> NDArray[np.float64]:
    """(80, 3) unit centres of the triangles of an icosahedron subdivided once [2]."""
    phi = (1 + 5**0.5) / 2
    vertices = np.array(
        [[-1, phi, 0], [1, phi, 0], [-1, -phi, 0], [1, -phi, 0],
         [0, -1, phi], [0, 1, phi], [0, -1, -phi], [0, 1, -phi],
         [phi, 0, -1], [phi, 0, 1], [-phi, 0, -1], [-phi, 0, 1]], dtype=float)  # fmt: skip
    vertices /= np.linalg.norm(vertices, axis=1, keepdims=True)
    distance = np.linalg.norm(vertices[:, None] - vertices[None], axis=2)
    adjacent = np.isclose(distance, distance[distance > 0].min())
    faces = [
        (i, j, k)
        for i in range(12)
        for j in range(i + 1, 12)
        for k in range(j + 1, 12)
        if adjacent[i, j] and adjacent[j, k] and adjacent[i, k]
    ]
    centres = []
    for i, j, k in faces:
        a, b, c = vertices[i], vertices[j], vertices[k]
        ab, bc, ca = (a + b) / 2, (b + c) / 2, (c + a) / 2
        centres += [(a + ab + ca) / 3, (b + bc + ab) / 3, (c + ca + bc) / 3, (ab + bc + ca) / 3]
    result = np.array(centres)
    return result / np.linalg.norm(result, axis=1, keepdims=True)


@cache
def _section_lookup() -> NDArray[np.intp]:
    """Section of each cell of a fine equal-area grid (z bands x longitude), by nearest centre."""
    z = (np.arange(LOOKUP_BANDS) + 0.5) / LOOKUP_BANDS * 2 - 1
    longitude = (np.arange(2 * LOOKUP_BANDS) + 0.5) / (2 * LOOKUP_BANDS) * 2 * np.pi - np.pi
    zz, ll = np.meshgrid(z, longitude, indexing="ij")
    r = np.sqrt(1 - zz**2)
    cells = np.stack([r * np.cos(ll), r * np.sin(ll), zz], axis=-1).reshape(-1, 3)
    return np.argmax(cells @ section_centres().T, axis=1)


def section_of(directions: NDArray[np.float64]) -> NDArray[np.intp]:
    """The section [2] (0..79) of each direction (n,).

    Directions are binned on a 128 x 256 equal-area grid whose cells know their section: O(n),
    where testing every direction against 80 centres would cost 80 n.
    """
    band = np.minimum(((directions[:, 2] + 1) / 2 * LOOKUP_BANDS).astype(np.intp), LOOKUP_BANDS - 1)
    longitude = np.arctan2(directions[:, 1], directions[:, 0]) + np.pi
    sector = np.minimum(
        (longitude / (2 * np.pi) * 2 * LOOKUP_BANDS).astype(np.intp), 2 * LOOKUP_BANDS - 1
    )
    return _section_lookup()[band * 2 * LOOKUP_BANDS + sector]


def sections_visited(directions: NDArray[np.float64]) -> NDArray[np.bool_]:
    """(80,) mask of the sections [2] holding at least one direction."""
    visited = np.zeros(SECTIONS, dtype=bool)
    visited[section_of(directions)] = True
    return visited


def sections_summary(directions: NDArray[np.float64]) -> dict[str, float | int]:
    """Section coverage [2] of unit directions (n, 3)."""
    return _sections_summary(sections_visited(directions))


def _sections_summary(visited: NDArray[np.bool_]) -> dict[str, float | int]:
    return {
        "sections_visited": int(visited.sum()),
        "sections_total": SECTIONS,
        "sections_share": float(visited.mean()),
    }


def coverage_summary(directions: NDArray[np.float64]) -> dict[str, float | int]:
    """Gap error and section coverage of unit directions (n, 3)."""
    return {"gap_error_pct": gap_error_pct(directions), **sections_summary(directions)}


def grid_cells(directions: NDArray[np.float64], rows: int, columns: int) -> NDArray[np.intp]:
    """The cell of each unit direction (n, 3) in an equal-area latitude-longitude grid (rows of
    equal height in z from the north down, columns from longitude -180 deg): flat indices
    `row * columns + column`, for a map a person reads."""
    z = np.clip(directions[:, 2], -1, 1)
    row = rows - 1 - np.clip(((z + 1) / 2 * rows).astype(np.intp), 0, rows - 1)
    turn = (np.arctan2(directions[:, 1], directions[:, 0]) + np.pi) / (2 * np.pi)
    return row * columns + (turn * columns).astype(np.intp) % columns


def fixed_centre(samples: NDArray[np.float64]) -> NDArray[np.float64] | None:
    """The centre of a sphere fit of samples (n, 3), or None where they do not fix it to
    MAX_CENTRE_ERROR of the radius (a rest's blob of noise, an arc): directions about it would
    say nothing of where the sensor pointed."""
    try:
        fit = sphere_fit(samples)
    except DegenerateDataError:
        return None
    errors = parameter_std_errors(samples, fit.A, fit.b, "sphere")
    if errors is None or max(errors["b"]) > MAX_CENTRE_ERROR:
        return None
    return np.asarray(-np.linalg.solve(fit.A, fit.b))


class RunningCoverage:
    """The coverage of a capture as its blocks arrive: directions about the centre of a sphere
    fit, redone as the capture grows by REFIT_GROWTH. Mid-range would be cheaper, but one glitch
    (a bad byte, a magnet going past) moves it for the rest of the capture; the fit barely
    notices.

    Directions mean nothing about a centre the samples do not fix: about the middle of a rest's
    blob of noise they point everywhere, and a sensor lying still would fill the map. So nothing
    is counted, and `summary` stays empty, until a fit of FIT_FROM samples or more fixes its
    centre to MAX_CENTRE_ERROR of the radius; then every sample so far is counted about it.

    Each block is counted into MotionCal's regions, the 80 sections and a map's grid as it
    arrives, so a long capture forgets no direction: a quick sweep followed by minutes of rest
    keeps its coverage. The fit takes the thinned history; where a refit moves the centre by
    more than RECOUNT_SHIFT of the radius, the counts are made again about it from that history
    (each sample kept standing for `stride` of them: exact until the capture is thinned).
    """

    REFIT_GROWTH = 0.05
    FIT_FROM = 50
    RECOUNT_SHIFT = 0.01

    def __init__(self, grid: tuple[int, int] = (1, 1)) -> None:
        self.grid = grid  # a map's rows and columns, counted in `grid_counts`
        self._centre: NDArray[np.float64] | None = None
        self._radius = 0.0
        self._fitted_on = 0
        self._history = ThinnedRows(3)
        self.region_counts = np.zeros(100, dtype=np.intp)
        self.section_counts = np.zeros(SECTIONS, dtype=np.intp)
        self.grid_counts = np.zeros(grid[0] * grid[1], dtype=np.intp)
        self.summary: dict[str, float | int] = {}

    def add(self, samples: NDArray[np.float64]) -> bool:
        """New samples (n, 3); True when the counts and summary were updated."""
        if not len(samples):
            return False
        self._history.add(samples)
        seen = self._history.seen
        recounted = False
        if seen - self._fitted_on >= self.REFIT_GROWTH * self._fitted_on:
            recounted = self._refit()
            self._fitted_on = seen
        if self._centre is None:
            return False  # kept in the history: counted once a fit fixes the centre
        if not recounted:
            self._count(samples, self._centre, 1)
        self.summary = {
            "gap_error_pct": _gap_error(self.region_counts),
            **_sections_summary(self.section_counts > 0),
        }
        return True

    @property
    def samples(self) -> NDArray[np.float64]:
        """The samples so far (n, 3), thinned evenly past MAX_KEPT."""
        return self._history.rows

    def _refit(self) -> bool:
        """A new centre, and whether the counts were made again about it (from the history,
        which holds the newest block): where it moved, or where nothing is thinned yet and
        they come out exact. A fit that leaves the centre loose keeps the one before."""
        centre = self._fitted_centre()
        if centre is None:
            return False
        moved = (
            self._centre is None
            or np.linalg.norm(centre - self._centre) > self.RECOUNT_SHIFT * self._radius
        )
        self._centre = centre
        self._radius = float(np.median(row_norms(self.samples - centre)))
        if not (moved or self._history.stride == 1):
            return False
        self.region_counts[:] = self.section_counts[:] = self.grid_counts[:] = 0
        self._count(self.samples, centre, self._history.stride)
        return True

    def _count(self, samples: NDArray[np.float64], centre: NDArray[np.float64], each: int) -> None:
        """Count samples (n, 3) about `centre`, each standing for `each` of the capture's."""
        directions = unit_directions(samples - centre)
        self.region_counts += each * np.bincount(region_of(directions), minlength=100)
        self.section_counts += each * np.bincount(section_of(directions), minlength=SECTIONS)
        cells = grid_cells(directions, *self.grid)
        self.grid_counts += each * np.bincount(cells, minlength=len(self.grid_counts))

    def _fitted_centre(self) -> NDArray[np.float64] | None:
        return None if len(self.samples) < self.FIT_FROM else fixed_centre(self.samples)
