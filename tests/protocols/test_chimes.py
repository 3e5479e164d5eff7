import numpy as np

from protocols.cadence import Phase
from protocols.chimes import PEAK, PHASE_NOTES, SAMPLE_RATE, default_chimes


def dominant_hz(samples: np.ndarray) -> float:
    spectrum = np.abs(np.fft.rfft(samples * np.hanning(len(samples))))
    return float(np.fft.rfftfreq(len(samples), 1 / SAMPLE_RATE)[np.argmax(spectrum)])


def test_each_phase_has_its_own_pitch():
    chimes = default_chimes()
    for phase in Phase:
        first_note = chimes.phases[phase].samples[: int(0.1 * SAMPLE_RATE)]
        assert abs(dominant_hz(first_note) - PHASE_NOTES[phase][0]) < 15
    waves = [chimes.phases[p].samples for p in Phase]
    assert len({w.tobytes() for w in waves}) == 4


def test_inhale_rises_and_exhale_falls():
    chimes = default_chimes()
    tail = slice(int(0.2 * SAMPLE_RATE), int(0.4 * SAMPLE_RATE))
    assert dominant_hz(chimes.phases[Phase.INHALE].samples[tail]) > 700
    assert dominant_hz(chimes.phases[Phase.EXHALE].samples[tail]) < 600


def test_no_clipping_no_clicks_and_silence_at_the_end():
    chimes = default_chimes()
    for chime in [*chimes.phases.values(), chimes.countdown, chimes.end]:
        s = chime.samples
        assert s.dtype == np.float32
        assert np.max(np.abs(s)) <= PEAK + 1e-6
        assert abs(s[0]) < 0.01 and abs(s[-1]) < 0.01
        assert np.max(np.abs(s[-int(0.01 * SAMPLE_RATE) :])) < 0.02
        assert 0.2 < chime.duration_s < 2.5
        assert len(chime.pcm16()) == 2 * len(s)
    assert chimes.end.duration_s > chimes.phases[Phase.INHALE].duration_s
