"""Writing frames of raw RGBA pixels to a video file: an MP4 through an ffmpeg process, or a GIF
with Pillow.  Each writer has ``write(frame)``, ``finish()`` (the file is then complete) and
``kill()`` (stop at once, leaving the file to be removed by the caller).

The ffmpeg is the one that imageio-ffmpeg finds: ``$IMAGEIO_FFMPEG_EXE``, the binary that its
PyPI wheel ships, or a system one.  It runs in a session of its own, so that a Ctrl-C reaches
only linkedftc, which kills it and waits for it before removing the partial file.
"""

from __future__ import annotations

import contextlib
import subprocess
import tempfile
from fractions import Fraction
from pathlib import Path
from typing import Any

from ..errors import LinkedFTCError
from ..interrupts import deferred_interrupts


def find_ffmpeg() -> str | None:
    """The ffmpeg that imageio-ffmpeg finds ($IMAGEIO_FFMPEG_EXE, its own binary, a system
    one), or None when there is none that runs."""
    try:
        import imageio_ffmpeg

        exe = imageio_ffmpeg.get_ffmpeg_exe()
    except (ImportError, RuntimeError):
        return None
    try:
        ok = subprocess.run([exe, "-hide_banner", "-version"], capture_output=True, timeout=20).returncode == 0
    except (OSError, subprocess.SubprocessError):
        return None
    return exe if ok else None


class FFmpegWriter:
    """An ffmpeg process that encodes raw RGBA frames from its stdin into H.264 (MPEG-4 part 2
    where that encoder is missing), in a session of its own (see the module's docstring)."""

    def __init__(self, exe: str, path: Path, size: tuple[int, int], fps: float):
        codecs = subprocess.run([exe, "-hide_banner", "-encoders"], capture_output=True, text=True).stdout
        codec = ["-vcodec", "libx264", "-preset", "veryfast", "-crf", "23"] if " libx264 " in codecs else \
            ["-vcodec", "mpeg4", "-q:v", "4"]
        rate = str(Fraction(fps).limit_denominator(1001))
        cmd = [exe, "-y", "-hide_banner", "-loglevel", "error", "-f", "rawvideo", "-vcodec", "rawvideo",
               "-s", f"{size[0]}x{size[1]}", "-pix_fmt", "rgba", "-r", rate, "-i", "-", "-an", *codec,
               "-pix_fmt", "yuv420p", "-movflags", "+faststart", "-f", "mp4", str(path)]
        self.log = tempfile.TemporaryFile()
        self.proc = subprocess.Popen(cmd, stdin=subprocess.PIPE, stdout=subprocess.DEVNULL, stderr=self.log,
                                     start_new_session=True)

    def write(self, frame) -> None:
        """Send one RGBA frame to ffmpeg (one error line if ffmpeg stopped)."""
        try:
            self.proc.stdin.write(frame)  # type: ignore[union-attr]
        except BrokenPipeError:
            self.proc.wait()
            raise LinkedFTCError(f"ffmpeg stopped while encoding ({self._last_line()})") from None

    def finish(self) -> None:
        """Close the input and wait for ffmpeg to finish the file (one error line if it failed)."""
        with contextlib.suppress(BrokenPipeError):
            self.proc.stdin.close()  # type: ignore[union-attr]
        if self.proc.wait() != 0:
            raise LinkedFTCError(f"ffmpeg failed with exit code {self.proc.returncode} ({self._last_line()})")
        self.log.close()

    def kill(self) -> None:
        """Stop ffmpeg at once (an interrupted animation), leaving no process behind."""
        with deferred_interrupts():
            if self.proc.poll() is None:
                self.proc.kill()
            self.proc.wait()
            with contextlib.suppress(OSError):
                self.proc.stdin.close()  # type: ignore[union-attr]
            self.log.close()

    def _last_line(self) -> str:
        self.log.seek(0)
        lines = self.log.read().decode(errors="replace").strip().splitlines()
        return lines[-1] if lines else "no message"


class GifWriter:
    """Frames kept as palette images (one byte a pixel), written by Pillow at the end."""

    def __init__(self, path: Path, size: tuple[int, int], fps: float):
        self.path, self.size, self.duration = path, size, 1000.0 / fps
        self.frames: list[Any] = []

    def write(self, frame) -> None:
        """Quantize one RGBA frame to 96 colours and keep it (a GIF is written whole at the end)."""
        from PIL import Image

        rgba = Image.frombuffer("RGBA", self.size, frame, "raw", "RGBA", 0, 1)
        self.frames.append(rgba.convert("RGB").quantize(colors=96, method=Image.Quantize.FASTOCTREE))

    def finish(self) -> None:
        """Write the GIF of the frames kept."""
        first, *rest = self.frames
        first.save(self.path, format="GIF", save_all=True, append_images=rest, duration=self.duration, loop=0)

    def kill(self) -> None:
        """Drop the frames kept (an interrupted animation)."""
        self.frames.clear()
