"""The thread pool (shading.parallel): every threaded pass gives bit-identical results on
one thread and on several, and the rasterisation cache serves exactly what it stored."""

import threading
import time

import numpy as np
import pytest

import addon.shading.illumination as illumination_module
import addon.shading.normals as normals_module
import addon.shading.raster as raster_module
from addon.shading import parallel, raster_cache
from addon.shading.illumination import Light, Lighting, SurfaceSamples, Viewer, illuminate
from addon.shading.materials import Material, Materials
from addon.shading.mesh import MeshArrays
from addon.shading.normals import face_normals, vertex_normals
from addon.shading.raster import UVRaster
from addon.shading.vectors import normalize
from geometry import face_subset, mesh_of

rng = np.random.default_rng(14)
THREADS = (2, 3, 8)


def wavy_grid(side: int, triangles: bool = False) -> MeshArrays:
    """A displaced grid of quads (or of triangles: each quad cut in two), jittered."""
    x, y = np.meshgrid(np.linspace(-1, 1, side), np.linspace(-1, 1, side))
    z = 0.1 * np.sin(5 * x) * np.cos(5 * y)
    positions = np.stack([x.ravel(), y.ravel(), z.ravel()], 1) + rng.normal(scale=1e-3, size=(side * side, 3))
    i = np.arange(side - 1)
    a = (i[:, None] * side + i[None, :]).ravel()
    quads = np.stack([a, a + 1, a + side + 1, a + side], 1)
    if triangles:
        faces = np.concatenate([quads[:, [0, 1, 2]], quads[:, [0, 2, 3]]])
        return MeshArrays(positions, faces.ravel(), np.arange(0, faces.size, 3))
    return MeshArrays(positions, quads.ravel(), np.arange(0, quads.size, 4))


def mixed_mesh() -> MeshArrays:
    """Triangles, quads and pentagons in one mesh (the per-size branches of face_normals)."""
    grid = wavy_grid(40)
    faces = grid.corner_verts.reshape(-1, 4).tolist()
    out = []
    for k, face in enumerate(faces):
        out += [face[:3], [face[0], face[2], face[3]]] if k % 2 else [face]
    out.append([0, 1, 2, 42, 40])  # a pentagon (Newell's sum in full)
    return mesh_of(grid.positions, out)


@pytest.fixture(autouse=True)
def small_chunks(monkeypatch):
    """Chunks small enough that every pass below has many of them."""
    monkeypatch.setattr(normals_module, "FACE_CHUNK", 97)
    monkeypatch.setattr(illumination_module, "CHUNK", 1001)


@pytest.mark.parametrize("threads", THREADS)
@pytest.mark.parametrize("mesh", [wavy_grid(60), wavy_grid(50, triangles=True), mixed_mesh()], ids=["quads", "tris", "mixed"])
def test_face_and_vertex_normals_are_bit_identical_on_several_threads(mesh, threads):
    with parallel.using(1):
        faces1 = face_normals(mesh)
        vertex1 = {w: vertex_normals(mesh, w, faces1)[0] for w in ("UNIFORM", "AREA", "ANGLE")}
    with parallel.using(threads):
        faces = face_normals(mesh)
        vertex = {w: vertex_normals(mesh, w, faces)[0] for w in ("UNIFORM", "AREA", "ANGLE")}
    np.testing.assert_array_equal(faces.vectors, faces1.vectors)
    np.testing.assert_array_equal(faces.areas, faces1.areas)
    for weighting, normals in vertex.items():
        np.testing.assert_array_equal(normals, vertex1[weighting])


@pytest.mark.parametrize("threads", THREADS)
def test_illumination_is_bit_identical_on_several_threads(threads):
    n = 20_000
    points, normals = rng.normal(size=(n, 3)), normalize(rng.normal(size=(n, 3)))
    table = Materials.from_list([Material(), Material(ks=0.8, shininess=40, specular_model="BLINN"), Material(kd=0.3)])
    setup = Lighting(
        lights=(Light("POINT", position=(1, 2, 3)), Light("SUN", axis=(0, 1, 1))),
        viewer=Viewer(position=(0, 0, 10)), attenuation=(1, 0.1, 0.01),
    )
    materials = table.at(rng.integers(0, 3, n))
    with parallel.using(1):
        one = illuminate(SurfaceSamples(points, normals), materials, setup)
    with parallel.using(threads):
        many = illuminate(SurfaceSamples(points, normals), materials, setup)
    np.testing.assert_array_equal(many, one)


@pytest.mark.parametrize("threads", THREADS)
def test_raster_set_up_and_fast_phong_are_bit_identical_on_several_threads(threads, monkeypatch):
    """The raster's per-triangle set-up runs in chunks on the pool (fast Phong's stays on one
    thread: on two it measured slower, 166 against 144 ms on the bench sphere): the same
    texels, fallbacks and colours on one thread and on several."""
    import addon.shading.raster as raster_module
    import addon.shading.taylor as taylor_module
    import addon.shading.taylor_error as taylor_error_module
    from addon.shading.models import FastPhongShader, Surface

    monkeypatch.setattr(raster_module, "SETUP_TRIANGLES", 101)
    monkeypatch.setattr(taylor_module, "SETUP_CHUNK", 53)
    monkeypatch.setattr(taylor_error_module, "CHUNK", 61)
    mesh = wavy_grid(30, triangles=True)
    count = mesh.face_count
    triangles = np.arange(count * 3).reshape(-1, 3)  # each triangle is its face: corners 3k, 3k+1, 3k+2
    lighting = Lighting(lights=(Light("POINT", position=(0.3, 0.2, 0.6)), Light("SUN", axis=(0, 1, 1))),
                        viewer=Viewer(position=(0, -1, 2)), attenuation=(1, 0.5, 0.2))
    normals, _ = vertex_normals(mesh)
    uv = (mesh.positions[:, :2][mesh.corner_verts] + 1.0) / 2.0

    def bake():
        surface = Surface(mesh, Materials.from_list([Material()]), lighting, normals, triangles, np.arange(count))
        shader = FastPhongShader(surface)
        chunks = list(UVRaster(uv[triangles], 64, 64).chunks())
        return shader.exact, [(c.texel, shader(c.triangle, c.bary)) for c in chunks]

    with parallel.using(1):
        exact1, one = bake()
    with parallel.using(threads):
        exact, many = bake()
    np.testing.assert_array_equal(exact, exact1)
    assert 0 < np.count_nonzero(exact) < count  # a close point light: some fall back, not all
    for (t1, c1), (t, c) in zip(one, many, strict=True):
        np.testing.assert_array_equal(t, t1)
        np.testing.assert_array_equal(c, c1)


def random_uv_triangles(count: int) -> np.ndarray:
    centres = rng.uniform(-0.05, 1.05, size=(count, 1, 2))
    return centres + rng.normal(scale=0.03, size=(count, 3, 2))


@pytest.mark.parametrize("threads", THREADS)
def test_a_raster_set_up_on_the_pool_gives_the_samples_of_one_thread(threads, monkeypatch):
    """begin() sets the triangles up a piece a job on the pool (pieces of 500 here, so many
    jobs), one triangle far larger than a block among them (cut into bands of rows): the
    blocks then give the samples, the triangles' numbering and the degenerate count of one
    thread."""
    monkeypatch.setattr(raster_module, "SETUP_TRIANGLES", 500)
    uv = random_uv_triangles(3000)
    uv[1700] = [(0.0, 0.0), (1.0, 0.1), (0.2, 1.0)]  # its box: most of the image
    uv[10] = uv[11, 0]  # no area
    with parallel.using(1):
        alone = UVRaster(uv, 200, 150, candidates=2000)
        one = list(alone.chunks())
    with parallel.using(threads):
        raster = UVRaster(uv, 200, 150, candidates=2000)
        raster.begin()
        many = [c for chunks in parallel.ordered(raster.block_samples, raster.blocks()) for c in chunks]
    assert len(raster.blocks()) > 20 and sum(b.first == 1700 for b in raster.blocks()) > 1
    assert raster.degenerate == alone.degenerate >= 1
    for name in ("texel", "triangle", "bary"):
        np.testing.assert_array_equal(np.concatenate([getattr(c, name) for c in many]),
                                      np.concatenate([getattr(c, name) for c in one]))
    assert 1700 in np.concatenate([c.triangle for c in many])


@pytest.mark.parametrize("threads", THREADS)
def test_raster_blocks_on_threads_give_the_chunks_of_one_thread(threads):
    uv = random_uv_triangles(3000)
    raster = UVRaster(uv, 200, 150, candidates=2000)
    one = list(raster.chunks())
    assert len(one) > 10  # many chunks, so the blocks really run on several threads
    with parallel.using(threads):
        many = [c for chunks in parallel.ordered(raster.block_samples, raster.blocks()) for c in chunks]
    assert len(many) == len(one)
    for a, b in zip(one, many, strict=True):
        np.testing.assert_array_equal(a.texel, b.texel)
        np.testing.assert_array_equal(a.triangle, b.triangle)
        np.testing.assert_array_equal(a.bary, b.bary)


def test_ordered_runs_on_other_threads_and_keeps_the_order():
    seen = set()

    def work(k):
        seen.add(threading.get_ident())
        return k * k

    with parallel.using(4):
        assert list(parallel.ordered(work, range(200))) == [k * k for k in range(200)]
    assert threading.get_ident() not in seen  # the work ran on the pool's threads
    with parallel.using(1):
        seen.clear()
        assert list(parallel.ordered(work, range(5))) == [0, 1, 4, 9, 16]
        assert seen == {threading.get_ident()}  # threads=1: inline


def test_closing_ordered_early_leaves_no_work_running():
    started, finished = [], []
    gate = threading.Event()

    def work(k):
        started.append(k)
        gate.wait(5)
        finished.append(k)
        return k

    with parallel.using(2):
        results = parallel.ordered(work, range(100), ahead=4)
        gate.set()
        assert next(results) == 0
        results.close()  # an Esc: what had not started is cancelled, what had is waited for
    assert sorted(finished) == sorted(started)
    assert len(started) <= 6


def test_closing_ordered_early_stops_long_chunks_at_their_next_checkpoint():
    """A stopped AO bake waited for each chunk under way (a 3 s --timeout became a SIGKILL
    after the 10 s grace): a chunk that passes checkpoints ends at the first one after
    the caller gives up, and a chunk of a pass nobody gave up never raises."""
    steps, running = [], threading.Event()

    def long_chunk(k):
        if k == 0:
            return k
        running.set()
        for step in range(10_000):
            parallel.checkpoint()
            steps.append(step)
            time.sleep(0.001)
        return k

    with parallel.using(2):
        results = parallel.ordered(long_chunk, range(4), ahead=2)
        assert next(results) == 0
        assert running.wait(5)
        began = time.monotonic()
        results.close()
        assert time.monotonic() - began < 2.0  # 10,000 steps of 1 ms each had it run to the end
    assert len(steps) < 2000
    with parallel.using(2):
        assert list(parallel.ordered(lambda k: parallel.checkpoint() or k, range(8))) == list(range(8))
    parallel.checkpoint()  # the main thread: never raises


def test_a_worker_asking_for_chunks_runs_them_inline():
    def outer(part):
        return parallel.map_chunks(lambda inner: threading.get_ident(), 10, 3)

    with parallel.using(2):
        for idents in parallel.map_chunks(outer, 4, 1):
            assert len(set(idents)) == 1  # all inner chunks on the worker that asked


def test_worker_count_and_bad_settings():
    assert parallel.worker_count(0) >= 1
    assert parallel.worker_count(3) == 3
    with pytest.raises(ValueError):
        parallel.worker_count(-1)
    assert [(s.start, s.stop) for s in parallel.chunk_slices(10, 4)] == [(0, 4), (4, 8), (8, 10)]
    assert parallel.chunk_slices(0, 4) == []


def test_face_subset_is_the_faces_alone():
    mesh = mixed_mesh()
    picked = np.array([5, 0, len(mesh.face_starts) - 1])
    sub = face_subset(mesh, picked)
    np.testing.assert_array_equal(face_normals(sub).vectors, face_normals(mesh).vectors[:, picked])


# --- the rasterisation cache -----------------------------------------------------------------


def test_cache_key_changes_with_every_input_and_only_then():
    uv = random_uv_triangles(50)
    key = raster_cache.layout_key(uv, 64, 64)
    assert raster_cache.layout_key(uv.copy(), 64, 64) == key
    moved = uv.copy()
    moved[7, 1, 0] += 1e-6
    others = {
        raster_cache.layout_key(moved, 64, 64),
        raster_cache.layout_key(uv, 64, 32),
        raster_cache.layout_key(uv, 32, 64),
        raster_cache.layout_key(uv[::-1], 64, 64),  # the triangles' order is their numbering
        raster_cache.layout_key(uv[:-1], 64, 64),
        raster_cache.layout_key(uv, 64, 64, candidates=1000),
    }
    assert key not in others and len(others) == 6


def layout_of(uv, w, h):
    raster = UVRaster(uv, w, h)
    return raster_cache.RasterLayout(tuple(raster.chunks()), raster.degenerate)


def test_cache_serves_what_it_stored_read_only_and_stays_bounded(monkeypatch):
    raster_cache.clear()
    uv = random_uv_triangles(400)
    key = raster_cache.layout_key(uv, 128, 128)
    assert raster_cache.lookup(key) is None
    layout = layout_of(uv, 128, 128)
    shape = raster_cache.layout_shape(uv, 128, 128)
    raster_cache.store(key, layout, shape)
    served = raster_cache.lookup(key)
    assert served is layout and raster_cache.stats == {"hits": 1, "misses": 1}
    with pytest.raises(ValueError):
        served.chunks[0].bary[0, 0] = 2.0  # shared by later bakes: read-only
    # Bounded: a new layout that does not fit beside the first evicts it.
    other = layout_of(random_uv_triangles(400), 128, 128)
    monkeypatch.setattr(raster_cache, "MAX_BYTES", max(layout.nbytes, other.nbytes) + 1)
    raster_cache.store(b"other", other, shape)
    assert raster_cache.lookup(key) is None and raster_cache.lookup(b"other") is other
    # One larger than the bound is never stored.
    monkeypatch.setattr(raster_cache, "MAX_BYTES", 10)
    raster_cache.store(b"big", layout_of(uv, 64, 64), raster_cache.layout_shape(uv, 64, 64))
    assert raster_cache.lookup(b"big") is None
    raster_cache.clear()
    assert raster_cache.entries() == 0 and raster_cache.cached_bytes() == 0


@pytest.mark.parametrize("threads", [1, 2])
def test_raster_for_serves_a_stored_layout_and_hashes_off_the_path_when_none_can_match(threads):
    """With no entry of the UVs' shape and size no key can match: the raster is built at
    once and the key, hashed meanwhile, is the one :func:`layout_key` gives; with one, the
    stored layout of the same UVs is served, and other UVs of that shape are not."""
    raster_cache.clear()
    uv = random_uv_triangles(300)
    with parallel.using(threads):
        raster, layout, key = raster_cache.raster_for(uv, 96, 96)
        assert layout is None and raster is not None and raster_cache.stats["misses"] == 1
        assert key() == raster_cache.layout_key(uv, 96, 96)
        stored = raster_cache.RasterLayout(tuple(raster.chunks()), raster.degenerate)
        raster_cache.store(key(), stored, raster_cache.layout_shape(uv, 96, 96))
        raster, layout, key = raster_cache.raster_for(uv.copy(), 96, 96)
        assert raster is None and layout is stored and key() == raster_cache.layout_key(uv, 96, 96)
        moved = uv.copy()
        moved[3, 2, 1] += 1e-7
        raster, layout, key = raster_cache.raster_for(moved, 96, 96)  # same shape, other values
        assert layout is None and key() == raster_cache.layout_key(moved, 96, 96) != raster_cache.layout_key(uv, 96, 96)
        raster, layout, _ = raster_cache.raster_for(uv, 96, 48)  # no entry of this size
        assert layout is None
    assert raster_cache.stats == {"hits": 1, "misses": 3}
    raster_cache.clear()


@pytest.mark.parametrize("threads", [1, 2])
def test_background_work_gives_its_result_or_its_error_when_asked(threads):
    with parallel.using(threads):
        result = parallel.background(sum, [1, 2, 3])
        failed = parallel.background(int, "not a number")
        assert result() == 6 and result() == 6
        with pytest.raises(ValueError):
            failed()
