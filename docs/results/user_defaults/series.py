import numpy as np

def mackey_glass(T, tau=17, dt=0.1, seed=0):
    rng = np.random.default_rng(seed)
    sub = int(round(1 / dt)); hist = int(tau / dt)
    x = list(1.2 + 0.01 * rng.standard_normal(hist + 1))
    out = []
    for n in range((T + 300) * sub):
        xt, xd = x[-1], x[-1 - hist]
        x.append(xt + dt * (0.2 * xd / (1 + xd ** 10) - 0.1 * xt))
        if n % sub == 0: out.append(x[-1])
        if len(x) > 4 * hist: x = x[-(hist + 2):]
    return np.array(out[300:300 + T])

def lorenz(T, dt=0.02, sub=10):
    s = np.array([1.0, 1.0, 1.0]); out = []
    def f(v): return np.array([10 * (v[1] - v[0]), v[0] * (28 - v[2]) - v[1], v[0] * v[1] - 8 / 3 * v[2]])
    h = dt / sub
    for n in range((T + 500) * sub):
        k1 = f(s); k2 = f(s + h / 2 * k1); k3 = f(s + h / 2 * k2); k4 = f(s + h * k3)
        s = s + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        if n % sub == 0: out.append(s[0])
    return np.array(out[500:500 + T])

def bank(T=2000):
    t = np.arange(T, dtype=float)
    s = lambda p, ph=0.0: np.sin(2 * np.pi * t / p + ph)
    tune = {
        "sines3": s(6.3) + s(13.7, 0.4) + 0.8 * s(21.1, 1.0),
        "walk2": s(23.7) + 0.4 * s(7.9),
        "mg": mackey_glass(T),
    }
    rng = np.random.default_rng(7)
    held = {
        "sines3_units": 50 + 10 * (s(9.1) + 0.6 * s(17.9, 1.3) + 0.3 * s(31.4, 2.0)),
        "temperature": 20 + 3 * s(24) + 1.0 * s(168, 0.5),
        "figure8_2d": np.c_[s(40), s(20, 0.3)],
        "triangle": 2 / np.pi * np.arcsin(s(25)),
        "noisy_sine": s(15.7) + 0.05 * rng.standard_normal(T),
        "slow_sine": s(120),
        "am": (1 + 0.5 * s(97)) * s(11.3),
        "lorenz_x": lorenz(T),
    }
    chaotic = {"mg", "lorenz_x"}
    return tune, held, chaotic

def rossler(T, dt=0.1, sub=10):
    s = np.array([1.0, 1.0, 0.0]); out = []
    def f(v): return np.array([-v[1] - v[2], v[0] + 0.2 * v[1], 0.2 + v[2] * (v[0] - 5.7)])
    h = dt / sub
    for n in range((T + 500) * sub):
        k1 = f(s); k2 = f(s + h / 2 * k1); k3 = f(s + h / 2 * k2); k4 = f(s + h * k3)
        s = s + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        if n % sub == 0: out.append(s[0])
    return np.array(out[500:500 + T])

def fresh(T=2000):
    """Held-out series defined after the first two rounds of tuning."""
    t = np.arange(T, dtype=float)
    s = lambda p, ph=0.0: np.sin(2 * np.pi * t / p + ph)
    return {
        "sawtooth4": sum(s(30 / k) / k for k in range(1, 5)),
        "pulses": np.exp(-((t % 40) - 20) ** 2 / 8.0),
        "sines_3d": np.c_[s(5.7), s(12.2, 0.5), s(33.3, 1.0)],
        "offset1000": 1000 + 0.5 * s(7.3),
        "rossler_x": rossler(T),
        "beat": s(10.0) + s(10.7),
    }

def lorenz_z(T, dt=0.02, sub=10):
    s = np.array([1.0, 1.0, 1.0]); out = []
    def f(v): return np.array([10 * (v[1] - v[0]), v[0] * (28 - v[2]) - v[1], v[0] * v[1] - 8 / 3 * v[2]])
    h = dt / sub
    for n in range((T + 700) * sub):
        k1 = f(s); k2 = f(s + h / 2 * k1); k3 = f(s + h / 2 * k2); k4 = f(s + h * k3)
        s = s + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        if n % sub == 0: out.append(s[2])
    return np.array(out[700:700 + T])

def fresh3(T=2000):
    """Round 3: defined after the readout change, before any run on them."""
    t = np.arange(T, dtype=float)
    s = lambda p, ph=0.0: np.sin(2 * np.pi * t / p + ph)
    ph = t % 33
    return {
        "three_sines_b": s(4.7) + s(17.3, 0.3) + s(41.9, 2.1),
        "five_sines": sum(s(p, i) for i, p in enumerate([5.1, 8.3, 13.9, 22.7, 37.1])),
        "sines_2d_units": np.c_[100 + 20 * s(14.1), -3 + 0.1 * s(9.4, 1.0)],
        "square_soft": np.tanh(4 * s(36)),
        "sawtooth6": sum((-1) ** k * s(47 / k) / k for k in range(1, 7)),
        "pulses2": np.exp(-(ph - 10) ** 2 / 18) + 0.5 * np.exp(-(ph - 24) ** 2 / 18),
        "lorenz_z": lorenz_z(T),
    }

def fresh4(T=2000):
    """Round 4: defined before the ridge look on rounds 1-3, never tuned on."""
    t = np.arange(T, dtype=float)
    s = lambda p, ph=0.0: np.sin(2 * np.pi * t / p + ph)
    return {
        "sines4_units": 7 + 0.3 * (s(6.9) + s(15.2, 0.7) + s(26.5, 1.9) + s(53.0, 0.2)),
        "saw_smooth3": sum(s(28 / k) / k for k in range(1, 4)),
        "bumps": np.exp(-((t % 50) - 25) ** 2 / 40.0),
        "square_soft2": np.tanh(2.5 * s(21)),
        "mg_tau30": mackey_glass(T, tau=30),
        "lissajous_3d": np.c_[s(17), s(23, 1.0), np.cos(2 * np.pi * t / 31)],
    }
