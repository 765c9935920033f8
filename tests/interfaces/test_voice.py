"""Voice: command parsing, the controller's behaviour, and offline recognition of WAV fixtures."""

from __future__ import annotations

import csv
import math
from pathlib import Path

import pytest

from interfaces.clock import ManualClock
from interfaces.compat import tomllib
from interfaces.events import EventRecorder
from interfaces.types import Controller, Intent, OdometrySample, Velocity
from interfaces.voice import Recognition, VoiceConfig, VoiceController, parse_command

ROOT = Path(__file__).resolve().parents[2]
PROTOCOL = ROOT / "protocols" / "pilot.toml"
FIXTURES = ROOT / "tests" / "fixtures" / "voice"
RATE_HZ = 20.0


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ("turn left", Intent.TURN_LEFT),
        ("Turn  RIGHT.", Intent.TURN_RIGHT),
        ("speed up!", Intent.SPEED_UP),
        ("stop", Intent.STOP),
        ("stop it please", None),
        ("um, turn left please", None),
        ("speed of light", None),
        ("", None),
        (None, None),
    ],
)
def test_parse_command_is_exact(text: str | None, expected: Intent | None) -> None:
    assert parse_command(text) is expected


def test_protocol_section_maps_to_the_config() -> None:
    table = tomllib.loads(PROTOCOL.read_text())["conditions"]["voice"]
    config = VoiceConfig.from_mapping(table)
    assert (config.turn_angle_deg, config.speed_step, config.max_linear, config.engine) == (15.0, 0.07, 0.14, "sphinx")


@pytest.mark.parametrize(
    ("table", "message"),
    [
        ({"turn_angle": 15}, r"unknown key 'turn_angle' in the voice config"),
        ({"speed_step": 0}, r"speed_step = 0: expected a number > 0"),
        ({"engine": "siri"}, r"engine = 'siri': expected one of \['sphinx', 'google', 'whisper', 'vosk'\]"),
        ({"min_confidence_move": float("nan")}, r"min_confidence_move = nan: expected a finite number"),
        ({"min_margin_move": "1"}, r"min_margin_move = '1': expected a finite number"),
        ({"speed_step": 0.2}, r"speed_step = 0\.2: expected at most max_linear = 0\.14"),
        ({"turn_rate": True}, r"turn_rate = True: expected a number > 0"),
        ({"controller": "joystick"}, r"controller = 'joystick': expected 'voice'"),
    ],
)
def test_bad_protocol_values_are_named(table: dict, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        VoiceConfig.from_mapping(table)


class _Odom:
    """Odometry whose yaw the test sets by hand."""

    def __init__(self, yaw: float | None = 0.0) -> None:
        self.yaw = yaw

    def __call__(self) -> OdometrySample | None:
        return None if self.yaw is None else OdometrySample(0.0, 0.0, 0.0, self.yaw, 0.0, 0.0)


def _controller(odom: _Odom, events: EventRecorder | None = None) -> VoiceController:
    c = VoiceController(VoiceConfig(), odometry=odom, events=events or EventRecorder())
    c.start()
    return c


def test_speed_up_steps_to_the_cap_and_stop_halts_at_once() -> None:
    events = EventRecorder()
    c = _controller(_Odom(), events)
    assert isinstance(c, Controller)
    assert c.poll(0.0) == Velocity.ZERO
    speeds = []
    for i in range(3):
        assert c.handle_text("speed up", 0.1 * i) is Intent.SPEED_UP
        speeds.append(c.poll(0.1 * i + 0.05).linear)
    assert speeds == pytest.approx([0.07, 0.14, 0.14])
    assert c.handle_text("stop", 1.0) is Intent.STOP
    assert c.poll(1.0) == Velocity.ZERO
    heard = events.of_kind("voice_heard")
    assert [h["command"] for h in heard] == ["speed_up"] * 3 + ["stop"]
    assert events.of_kind("input")[0] == {"text": "speed up", "command": "speed_up", "source": "voice"}
    c.stop()
    assert c.poll(2.0) == Velocity.ZERO


def test_out_of_grammar_text_does_nothing_but_is_logged() -> None:
    events = EventRecorder()
    c = _controller(_Odom(), events)
    c.handle_text("speed up", 0.0)
    assert c.handle_text("what time is it", 0.5) is None
    assert c.poll(0.6) == Velocity(0.07, 0.0)
    assert events.of_kind("voice_heard")[-1] == {
        "text": "what time is it", "command": None, "confidence": None, "engine": "text"
    }


def test_turn_is_closed_loop_on_odometry_yaw() -> None:
    odom = _Odom(yaw=3.10)  # near +pi: the turn wraps through the yaw discontinuity
    c = _controller(odom)
    c.handle_text("speed up", 0.0)
    assert c.handle_text("turn left", 0.5) is Intent.TURN_LEFT
    assert c.poll(0.5) == Velocity(0.0, 0.3)  # stopped, turning left in place
    odom.yaw = 3.10 + math.radians(10.0) - 2 * math.pi
    assert c.poll(0.9) == Velocity(0.0, 0.3)
    odom.yaw = 3.10 + math.radians(14.6) - 2 * math.pi  # within the 0.5 deg tolerance
    assert c.poll(1.0) == Velocity.ZERO
    assert not c.turning
    assert c.poll(1.1) == Velocity.ZERO  # stands still after the turn


def test_turn_right_gives_up_after_the_timeout() -> None:
    events = EventRecorder()
    odom = _Odom(yaw=0.0)
    c = _controller(odom, events)
    c.handle_text("turn right", 10.0)
    assert c.poll(12.9) == Velocity(0.0, -0.3)
    assert c.poll(13.1) == Velocity.ZERO
    assert events.of_kind("fault") == [
        {"reason": "voice_turn_timeout", "detail": "turn_right: turned 0.0 of 15 deg in 3 s"}
    ]


def test_no_odometry_refuses_the_turn() -> None:
    events = EventRecorder()
    c = _controller(_Odom(yaw=None), events)
    c.handle_text("turn left", 0.0)
    assert c.poll(0.05) == Velocity.ZERO
    assert events.of_kind("fault")[0]["reason"] == "no_odometry"


def test_turn_through_the_simulated_robot_and_its_safety_gate() -> None:
    from interfaces.stretch import open_robot_link

    protocol = tomllib.loads(PROTOCOL.read_text())
    clock = ManualClock()
    link = open_robot_link("sim", protocol=protocol, condition="voice", clock=clock)
    with link:
        c = VoiceController(VoiceConfig.from_mapping(protocol["conditions"]["voice"]), odometry=link.latest_odometry)
        c.start()
        link.send(Velocity.ZERO)
        clock.advance(0.2)
        yaw0 = link.latest_odometry().yaw
        c.handle_text("turn left", clock.now())
        t_turn = clock.now()
        while c.turning and clock.now() - t_turn < 5.0:
            link.send(c.poll(clock.now()))
            clock.advance(1 / RATE_HZ)
        for _ in range(20):  # let the base settle
            link.send(c.poll(clock.now()))
            clock.advance(1 / RATE_HZ)
        turned = math.degrees(link.latest_odometry().yaw - yaw0)
    assert 13.5 <= turned <= 17.0
    assert 0.6 <= clock.now() - t_turn - 1.0 <= 2.0  # about 15 deg / 0.3 rad/s = 0.87 s


# -- offline recognition of the committed WAV fixtures ---------------------------------

def _manifest() -> list[dict[str, str]]:
    with (FIXTURES / "manifest.csv").open(newline="") as f:
        return list(csv.DictReader(f))


@pytest.fixture(scope="module")
def recognizer():
    from interfaces.voice import SphinxCommandRecognizer

    return SphinxCommandRecognizer()


def test_fixtures_are_16khz_mono_and_all_listed() -> None:
    import wave

    rows = _manifest()
    assert {r["file"] for r in rows} == {p.name for p in FIXTURES.glob("*.wav")}
    assert sum(bool(r["expected"]) for r in rows) >= 32 and sum(not r["expected"] for r in rows) >= 16
    for r in rows[::7]:
        with wave.open(str(FIXTURES / r["file"])) as w:
            assert (w.getframerate(), w.getnchannels(), w.getsampwidth()) == (16000, 1, 2)


def test_representative_subset_with_fixed_thresholds_keeps_its_measured_figures(recognizer) -> None:
    """Every third fixture (22 of 64; the benchmark decodes them all), the protocol's fixed thresholds.

    A regression bound on what these committed fixtures achieve (measured: 11 of 14 commands; the
    misses are rejected, not confused: two en-029+m4 turns below -27.5, and an en-gb-scotland+f2 "turn
    left" whose margin, 9.1, is under the 10 required; no wrong command; no out-of-grammar phrase
    accepted). It is not the 95 % goal: that is met only with the per-speaker enrolment (BENCHMARKS.md,
    `tacnav bench --only voice`).
    """
    rows = _manifest()[::3]
    commands = [r for r in rows if r["expected"]]
    oog = [r for r in rows if not r["expected"]]
    assert (len(commands), len(oog)) == (14, 8)
    got = {r["file"]: recognizer.recognize_file(FIXTURES / r["file"]).command for r in rows}
    correct = [r["file"] for r in commands if got[r["file"]] == Intent(r["expected"])]
    wrong = [r["file"] for r in commands if got[r["file"]] not in (None, Intent(r["expected"]))]
    moving = [r["text"] for r in oog if got[r["file"]] not in (None, Intent.STOP)]
    assert len(correct) >= 11, {r["file"]: got[r["file"]] for r in commands}
    assert wrong == [] and moving == []


def test_same_file_twice_gives_the_same_answer(recognizer) -> None:
    """The grammar pass survives repeated use (recognize_sphinx(grammar=) does not)."""
    path = FIXTURES / "cmd_speed_up_en-us_140.wav"
    first, second = recognizer.recognize_file(path), recognizer.recognize_file(path)
    assert first.command is Intent.SPEED_UP and second.command is Intent.SPEED_UP
    assert first.confidence == second.confidence


def test_out_of_grammar_speech_scores_below_commands(recognizer) -> None:
    command = recognizer.recognize_file(FIXTURES / "cmd_turn_right_en-us_185.wav")
    other = recognizer.recognize_file(FIXTURES / "oog_turn_the_page_en-gb-scotland-f2.wav")
    assert command.command is Intent.TURN_RIGHT
    assert other.command is None and other.text.startswith("turn")  # the grammar alone would have turned
    assert other.confidence < recognizer.min_confidence_move < command.confidence


def test_margin_rejects_a_phrase_the_confidence_alone_would_accept(recognizer) -> None:
    """"step up": heard as "speed up" above the threshold, but "stop" fits it almost as well."""
    from interfaces.voice import SphinxCommandRecognizer

    path = FIXTURES / "oog_step_up_en-us.wav"
    result = recognizer.recognize_file(path)
    assert result.text == "speed up" and result.confidence >= recognizer.min_confidence_move
    assert result.margin < recognizer.min_margin_move and result.runner_up is Intent.STOP
    assert result.command is None
    assert SphinxCommandRecognizer(min_margin_move=0.0).recognize_file(path).command is Intent.SPEED_UP


def test_a_clear_command_has_a_wide_margin_over_its_runner_up(recognizer) -> None:
    result = recognizer.recognize_file(FIXTURES / "cmd_turn_left_en-gb-x-rp-m3_140.wav")
    assert result.command is Intent.TURN_LEFT and result.margin >= recognizer.min_margin_move
    assert result.runner_up is Intent.TURN_RIGHT


def test_bad_margin_is_named() -> None:
    from interfaces.voice import SphinxCommandRecognizer

    with pytest.raises(ValueError, match=r"min_margin_move = inf: expected a finite number"):
        SphinxCommandRecognizer(min_margin_move=math.inf)


def test_microphone_callback_path_with_audio_data(recognizer) -> None:
    """The background listener's callback, fed AudioData read by SpeechRecognition's AudioFile."""
    import speech_recognition as sr

    events = EventRecorder()
    c = VoiceController(VoiceConfig(), odometry=_Odom(), events=events, clock=ManualClock(5.0), recognizer=recognizer)
    c.start()
    with sr.AudioFile(str(FIXTURES / "cmd_speed_up_en-gb-x-rp-m3_140.wav")) as source:
        audio = sr.Recognizer().record(source)
    c._on_audio(None, audio)
    assert c.poll(5.05) == Velocity(0.07, 0.0)
    heard = events.of_kind("voice_heard")[0]
    assert heard["command"] == "speed_up" and heard["engine"] == "sphinx" and heard["confidence"] > -30


def test_recognition_result_with_no_command_is_logged_with_confidence() -> None:
    events = EventRecorder()
    c = _controller(_Odom(), events)
    c.handle_recognition(Recognition("turn left", None, -80.0, "SIL T AH SIL"), 1.0)
    assert c.poll(1.05) == Velocity.ZERO
    assert events.of_kind("voice_heard")[0]["confidence"] == -80.0


def test_cli_prints_the_command_or_nothing(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    from study.cli import main

    assert main(["voice", "recognize", str(FIXTURES / "cmd_stop_en-us_140.wav")]) == 0
    assert capsys.readouterr().out == "stop\n"
    assert main(["voice", "recognize", str(FIXTURES / "oog_hello_there_en-us.wav")]) == 0
    assert capsys.readouterr().out == ""
    assert main(["voice", "recognize", str(tmp_path / "missing.wav")]) == 2
    assert "missing.wav' not found" in capsys.readouterr().err
    bad = tmp_path / "notes.wav"
    bad.write_text("not audio")
    assert main(["voice", "recognize", str(bad)]) == 2
    err = capsys.readouterr().err
    assert "is not a PCM WAV, AIFF or FLAC audio file" in err and err.count("\n") == 1


def test_microphone_without_pyaudio_is_a_clear_error(recognizer) -> None:
    pytest.importorskip("speech_recognition")
    try:
        import pyaudio  # noqa: F401
    except ImportError:
        pass
    else:
        pytest.skip("PyAudio is installed: the microphone path would try a real device")
    from interfaces.errors import RecognizerError

    c = VoiceController(VoiceConfig(), odometry=_Odom(), microphone=True, recognizer=recognizer)
    with pytest.raises(RecognizerError, match=r"cannot open the microphone \(needs PyAudio and an input device\)"):
        c.start()


def test_online_engines_are_opt_in() -> None:
    from interfaces.voice import OnlineRecognizer

    assert VoiceConfig().engine == "sphinx"
    with pytest.raises(ValueError, match=r"engine = 'sphinx': expected one of \['google', 'whisper', 'vosk'\]"):
        OnlineRecognizer("sphinx")
    assert OnlineRecognizer("google").engine == "google"  # built without touching the network


def test_digital_silence_and_level_do_not_change_what_is_heard(recognizer, voice_heldout: Path) -> None:
    """One held-out voice's takes padded with exact zeros, as recorded (-20 .. -3 dBFS peak), rescaled to -20 and
    -3 dBFS peak, and with -50 dBFS of white noise added: the same commands (the bench counts every voice's)."""
    import zlib

    import numpy as np

    from interfaces.voice import read_wav_pcm16

    heldout = voice_heldout
    with (heldout / "manifest.csv").open(newline="") as f:
        rows = [r for r in csv.DictReader(f) if r["voice"] == "en-gb+Michael" and r["condition"] == "clean"
                and r["expected"]]
    assert len(rows) == 8
    for r in rows:
        x = np.frombuffer(read_wav_pcm16(heldout / r["file"]), dtype="<i2").astype(np.float64)
        assert np.count_nonzero(x[:2000]) == 0  # digital silence before the speech
        noise = np.random.default_rng(zlib.crc32(r["file"].encode())).standard_normal(len(x)) * 32767 * 10 ** (-50 / 20)
        variants = [x, x * 32767 * 10 ** (-20 / 20) / np.abs(x).max(), x * 32767 * 10 ** (-3 / 20) / np.abs(x).max(),
                    x + noise]
        heard = [recognizer.recognize_pcm(np.clip(np.round(v), -32768, 32767).astype("<i2").tobytes()).command
                 for v in variants]
        assert heard == [Intent(r["expected"])] * 4, r["file"]
