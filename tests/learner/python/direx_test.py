"""The direx Python bindings (learner/python). Skips only if CMake did not
build the module (DIREX_PYTHON_MODULE=absent); if it was built, an import
failure is an error."""
import os
import subprocess
import sys
import tempfile
import unittest

if os.environ.get("DIREX_PYTHON_MODULE") == "absent":
    raise unittest.SkipTest("direx Python module not built (pybind11-dev / python3-dev missing)")

import numpy as np  # noqa: E402
import direx  # noqa: E402

BIN = os.environ.get("DIREX_BIN_DIR", "")
SOURCE = os.environ.get("DIREX_SOURCE_DIR", "")


def direx_esn(*args):
    r = subprocess.run([os.path.join(BIN, "direx-esn"), *map(str, args)],
                       capture_output=True, text=True)
    if r.returncode != 0:
        raise AssertionError(f"direx-esn {' '.join(map(str, args))}: {r.returncode}\n{r.stderr}")
    return r.stdout


def sines(length):
    t = np.arange(length)
    return np.stack([np.sin(2 * np.pi * t / 6.3), np.sin(2 * np.pi * t / 13.7 + 0.4),
                     0.8 * np.sin(2 * np.pi * t / 21.1 + 1.0)], axis=1)


FAST_SINE = dict(lr=1.0, sr=0.8, input_scaling=0.2, bias_scaling=0.2, ridge=1e-10,
                 readout_uses_input=True)


class EsnTest(unittest.TestCase):
    def setUp(self):
        self.tmp = tempfile.TemporaryDirectory()
        self.dir = self.tmp.name

    def tearDown(self):
        self.tmp.cleanup()

    def test_bit_identical_to_the_cli(self):
        X = sines(1300)[:, :2]
        path = os.path.join(self.dir, "x.csv")
        np.savetxt(path, X, delimiter=",", fmt="%.17g")
        out = os.path.join(self.dir, "gen.npy")
        direx_esn("--first-seed", 5, "esn", "--input", path, "--train", 600, "--test", 500,
                  "--leak", 1, "--rho", 0.8, "--input-scaling", 0.2, "--bias-scaling", 0.2,
                  "--ridge", 1e-10, "--readout-input", 1, "--output", out)
        esn = direx.ESN(seed=5, **FAST_SINE).fit(X[:700])   # washout 100 + train 600
        Y = esn.generate(500)
        self.assertTrue(np.array_equal(Y, np.load(out)))
        self.assertLess(direx.nrmse(X[700:1200], Y), 0.01)

    def test_one_reservoir_many_fits(self):
        # The reservoir is built at the first fit and kept: a fit on other
        # data first, then on the CLI's training part, gives the CLI's bits.
        X = sines(1300)[:, :2]
        path = os.path.join(self.dir, "x.csv")
        np.savetxt(path, X, delimiter=",", fmt="%.17g")
        out = os.path.join(self.dir, "gen.npy")
        direx_esn("--first-seed", 5, "esn", "--input", path, "--train", 600, "--test", 500,
                  "--leak", 1, "--rho", 0.8, "--input-scaling", 0.2, "--bias-scaling", 0.2,
                  "--ridge", 1e-10, "--readout-input", 1, "--output", out)
        esn = direx.ESN(seed=5, **FAST_SINE)
        self.assertFalse(esn.built)
        esn.fit(X[300:1000])
        W_in = esn.core.W_in
        first = esn.core.W_out
        esn.fit(X[:700])
        self.assertTrue(np.array_equal(esn.core.W_in, W_in))
        self.assertFalse(np.array_equal(esn.core.W_out, first))
        self.assertTrue(np.array_equal(esn.generate(500), np.load(out)))
        # The readout's parameters may change between fits, the reservoir's not.
        esn.params.ridge = 1e-4
        esn.fit(X[:700])
        self.assertFalse(np.array_equal(esn.generate(500), np.load(out)))
        esn.params.spectral_radius = 0.5
        with self.assertRaisesRegex(ValueError, "spectral_radius changed after the reservoir"):
            esn.fit(X[:700])
        with self.assertRaisesRegex(ValueError, "3 dimensions, the ESN's reservoir was built for 2"):
            direx.ESN(seed=5, **FAST_SINE).fit(X[:700]).fit(sines(700))
        # reset() builds anew at the next fit, with the given keywords.
        esn.reset(ridge=1e-10)
        self.assertFalse(esn.built)
        esn.fit(X[:700])
        self.assertTrue(np.array_equal(esn.generate(500), np.load(out)))
        # initialize() builds without fitting; the fit after it is the same.
        again = direx.ESN(seed=5, **FAST_SINE).initialize(X[:700])
        self.assertTrue(again.built)
        self.assertTrue(np.array_equal(again.fit(X[:700]).generate(500), np.load(out)))

    def test_defaults_bit_identical_to_the_cli_and_scaled_to_the_series(self):
        # No options anywhere: UserEsnParams, input weights scaled to the
        # training part. A series in its own units (offset 40, std ~7).
        t = np.arange(1500)
        X = (40 + 8 * np.sin(2 * np.pi * t / 11.9) + 3 * np.sin(2 * np.pi * t / 28.3 + 1))[:, None]
        path = os.path.join(self.dir, "units.csv")
        np.savetxt(path, X, delimiter=",", fmt="%.17g")
        out = os.path.join(self.dir, "gen.npy")
        printed = direx_esn("--first-seed", 4, "esn", "--input", path, "--output", out)
        self.assertIn("inputs scaled to the series", printed)
        esn = direx.ESN(seed=4).fit(X[:1200])              # the CLI's split: test a fifth
        Y = esn.generate(300)
        self.assertTrue(np.array_equal(Y, np.load(out)))
        self.assertEqual(float(printed.split("nrmse ")[1].split()[0]), direx.nrmse(X[1200:], Y))
        self.assertLess(direx.nrmse(X[1200:], Y), 0.05)
        p, d = esn.params, direx.user_params()
        self.assertEqual((p.leak_rate, p.spectral_radius, p.ridge), (d.leak_rate, d.spectral_radius,
                                                                    d.ridge))
        # The input weights are those of the unscaled reservoir over the std.
        raw = direx.ESN(seed=4, input_scaling=d.input_scaling).fit(X[:1200])
        self.assertTrue(np.allclose(esn.core.W_in * X[:1200].std(), raw.core.W_in, rtol=1e-12))
        # A saved defaults model regenerates in the CLI as in Python.
        model = os.path.join(self.dir, "m.pb")
        esn.save(model)
        warm = os.path.join(self.dir, "warm.csv")
        np.savetxt(warm, X[:1200], fmt="%.17g")
        regen = os.path.join(self.dir, "regen.npy")
        direx_esn("regenerate", "--model", model, "--warmup", warm, "--steps", 300,
                  "--output", regen)
        self.assertTrue(np.array_equal(np.load(regen), Y))

    def test_outputs_are_new_float64_arrays_and_inputs_any_layout(self):
        X = sines(900)
        a = direx.ESN(seed=1, **FAST_SINE).fit(X[:600]).generate(50)
        self.assertEqual(a.shape, (50, 3))
        self.assertEqual(a.dtype, np.float64)
        self.assertTrue(a.flags["C_CONTIGUOUS"] and a.flags["OWNDATA"])
        # A Fortran-ordered float32 copy is converted, with results to float32 accuracy.
        b = direx.ESN(seed=1, **FAST_SINE).fit(np.asfortranarray(X[:600], np.float32)).generate(50)
        self.assertLess(np.max(np.abs(a - b)), 1e-3)
        with self.assertRaises(ValueError):
            direx.ESN().fit(np.zeros((10, 2, 2)))

    def test_c_contiguous_float64_inputs_are_not_copied(self):
        # NumPy reports its buffers to tracemalloc: running a long input
        # allocates the output alone when the input is read in place, and a
        # converted copy of the input besides when its layout needs one.
        import tracemalloc
        esn = direx.ESN(seed=1, **FAST_SINE).fit(sines(600))
        U = np.ascontiguousarray(np.tile(sines(1000), (100, 1)))       # (100000, 3)
        def peak(X):
            tracemalloc.start()
            esn.run(X)
            p = tracemalloc.get_traced_memory()[1]
            tracemalloc.stop()
            return p
        out_bytes = U.shape[0] * 3 * 8
        self.assertLess(peak(U), 1.2 * out_bytes)
        self.assertGreater(peak(U.astype(np.float32)), 1.8 * out_bytes)
        self.assertGreater(peak(np.asfortranarray(U)), 1.8 * out_bytes)

    def test_save_load_warmup_continues_identically(self):
        X = sines(900)[:, :1]
        esn = direx.ESN(seed=3, **FAST_SINE).fit(X[:600])
        Y = esn.generate(200)
        path = os.path.join(self.dir, "esn.pb")
        esn.save(path)
        back = direx.ESN.load(path).warmup(X[:600])
        self.assertTrue(np.array_equal(back.generate(200), Y))
        # The CLI regenerates the Python-saved model the same way.
        warm = os.path.join(self.dir, "warm.csv")
        np.savetxt(warm, X[:600], fmt="%.17g")
        out = os.path.join(self.dir, "regen.npy")
        direx_esn("regenerate", "--model", path, "--warmup", warm, "--steps", 200, "--output", out)
        self.assertTrue(np.array_equal(np.load(out), Y))

    def test_input_output_mapping_and_run(self):
        U = sines(800)[:, :2]
        Y = (0.5 * U[:, 0] - 0.3 * U[:, 1] ** 2)[:, None]
        esn = direx.ESN(seed=2, ridge=1e-8).fit(U[:600], Y[:600])
        P = esn.run(U[600:])
        self.assertEqual(P.shape, (200, 1))
        self.assertLess(direx.nrmse(Y[600:], P), 0.1)
        # With the defaults, the same bits as direx-esn esn --target (the
        # readout of a mapping reads u too: user_params(closed_loop=False)).
        u, y, out = (os.path.join(self.dir, n) for n in ("u.npy", "y.csv", "run.npy"))
        np.save(u, U)
        np.savetxt(y, Y, fmt="%.17g")
        direx_esn("--first-seed", 2, "esn", "--input", u, "--target", y, "--test", 200,
                  "--output", out)
        esn = direx.ESN(seed=2).fit(U[:600], Y[:600])
        self.assertTrue(esn.params.readout_uses_input)
        self.assertTrue(np.array_equal(esn.run(U[600:]), np.load(out)))

    def test_quickstart_example_runs(self):
        script = os.path.join(SOURCE, "learner", "python", "examples", "quickstart.py")
        r = subprocess.run([sys.executable, script], capture_output=True, text=True)
        self.assertEqual(r.returncode, 0, r.stderr)
        self.assertLess(float(r.stdout.rsplit(":", 1)[1]), 1e-3, r.stdout)

    def test_bad_files_raise_with_file_line_and_column(self):
        path = os.path.join(self.dir, "ragged.csv")
        with open(path, "w") as f:
            f.write("a,b\n1,2\n3\n")
        with self.assertRaises(direx.SeriesFileError) as cm:
            direx.read_series(path)
        self.assertIn(path + ", line 3, column 2: ragged row", str(cm.exception))


class ConceptorTest(unittest.TestCase):
    def setUp(self):
        self.tmp = tempfile.TemporaryDirectory()
        self.dir = self.tmp.name

    def tearDown(self):
        self.tmp.cleanup()

    def test_conceptors_bit_identical_to_the_cli(self):
        X = sines(1400)
        path = os.path.join(self.dir, "sines.csv")
        np.savetxt(path, X, delimiter=",", fmt="%.17g", header="a,b,c", comments="")
        cont = os.path.join(self.dir, "cont.npy")
        model = os.path.join(self.dir, "net.pb")
        out = direx_esn("--first-seed", 2, "conceptor", "--patterns-file", path,
                        "--dims-per-pattern", 1, "--output", cont, "--save", model)
        # The same protocol in Python: load the training part, choose each
        # aperture by validation, continue from the last driven state.
        horizon = 84
        net = direx.load_patterns([X[:-horizon, j] for j in range(3)], names=["a", "b", "c"],
                                  seed=2)
        cli_cont = np.load(cont)
        for j in range(3):
            aperture = net.select_aperture(j, "validation")
            line = [ln for ln in out.splitlines() if ln.startswith("abc"[j] + ": ")][0]
            self.assertEqual(float(line.rsplit("aperture ", 1)[1]), aperture, line)
            y = net.regenerate(horizon, primitive=j, x0=net.last_state(j))
            self.assertTrue(np.array_equal(y[:, 0], cli_cont[:, j]))
            self.assertLess(direx.nrmse(X[-horizon:, j], y[:, 0]), 0.05)
        # The saved network regenerates in Python as `direx-esn regenerate` does.
        loaded = direx.load(model)
        self.assertEqual(loaded.names, ["a", "b", "c"])
        regen = os.path.join(self.dir, "regen.npy")
        direx_esn("regenerate", "--model", model, "--primitive", 1, "--steps", 100,
                  "--output", regen)
        self.assertTrue(np.array_equal(loaded.regenerate(100, primitive=1), np.load(regen)))
        # Save from Python, load again: the same bits.
        again = os.path.join(self.dir, "again.pb")
        loaded.save(again)
        self.assertTrue(np.array_equal(direx.load(again).conceptor(2), loaded.conceptor(2)))

    def test_boolean_operations_and_morphing(self):
        X = sines(1500)
        net = direx.load_patterns([X[:, 0], X[:, 1]], apertures=[10.0, 10.0])
        C, B = net.conceptor(0), net.conceptor(1)
        self.assertLess(np.max(np.abs(direx.and_(C, C) - direx.adapt_aperture(C, 2 ** -0.5))), 1e-7)
        self.assertLess(np.max(np.abs(direx.or_(C, C) - direx.adapt_aperture(C, 2 ** 0.5))), 1e-7)
        self.assertTrue(np.allclose(direx.not_(direx.not_(B)), B, atol=1e-15))
        # De Morgan.
        lhs = direx.not_(direx.or_(C, B))
        rhs = direx.and_(direx.not_(C), direx.not_(B))
        self.assertLess(np.max(np.abs(lhs - rhs)), 1e-7)
        # C from R through the module equals the network's own.
        self.assertLess(np.max(np.abs(direx.conceptor(net.correlation(0), 10.0) - C)), 1e-12)
        # A blend with all weight on one primitive is that primitive.
        self.assertTrue(np.array_equal(net.regenerate(50, blend=[1.0, 0.0]), net.regenerate(50, primitive=0)))
        m = direx.morph([C, B], [0.25, 0.75])
        self.assertLess(np.max(np.abs(m - (0.25 * C + 0.75 * B))), 1e-15)
        # Morphing: the period of the output moves from one pattern's to the other's.
        def period(y):
            z = y[:, 0] - y[:, 0].mean()
            ups = np.nonzero((z[:-1] < 0) & (z[1:] >= 0))[0]
            return np.mean(np.diff(ups))
        periods = [period(net.regenerate(600, blend=[1 - mu, mu])[200:]) for mu in (0, 0.5, 1)]
        self.assertAlmostEqual(periods[0], 6.3, delta=0.2)
        self.assertAlmostEqual(periods[2], 13.7, delta=0.4)
        self.assertTrue(periods[0] < periods[1] < periods[2], periods)


if __name__ == "__main__":
    unittest.main()
