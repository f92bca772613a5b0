"""The projector's full-screen window (pygame, the ``projector`` extra; nothing else imports pygame).

:class:`FullScreen` opens a borderless full-screen window on display ``display`` (0: the first; a
projector is usually the second, 1), checks that its size is the projector's (the homography is in the
projector's pixels: a window of another size would put everything in the wrong place), and shows BGR
frames. Escape or ``q`` in the window, or closing it, sets :attr:`FullScreen.closed`.

Entry points: :func:`check_display`, :class:`FullScreen`.
"""

from __future__ import annotations

import os
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .exceptions import DisplayError


def _pygame() -> Any:
    """The pygame module (without its start-up banner), or :class:`DisplayError`."""
    os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")
    try:
        import pygame
    except ImportError as ex:
        raise DisplayError(
            f"the full-screen window needs pygame (pip install -e '.[projector]'): {ex}; "
            "or run headless (headless_dir)"
        ) from None
    return pygame


def check_display(width_px: int, height_px: int, display: int = 0) -> None:
    """Raise :class:`DisplayError` unless pygame and display ``display`` of ``width_px`` x ``height_px``
    are there (the window itself is opened later, on the thread that draws)."""
    pygame = _pygame()
    try:
        pygame.display.init()
        _check(pygame, width_px, height_px, display)
    except pygame.error as ex:
        raise DisplayError(f"cannot use display {display}: {ex}") from None
    finally:
        pygame.display.quit()


def _check(pygame: Any, width_px: int, height_px: int, display: int) -> None:
    n = pygame.display.get_num_displays()
    if not 0 <= display < n:
        raise DisplayError(f"display {display} does not exist: this machine has displays 0..{n - 1}")
    w, h = pygame.display.get_desktop_sizes()[display]
    if (w, h) != (width_px, height_px):
        raise DisplayError(
            f"display {display} is {w}x{h} px but the homography is for a {width_px}x{height_px} px "
            "projector: set the projector's native resolution, or calibrate at this one"
        )


class FullScreen:
    """A full-screen window of ``width_px`` x ``height_px`` on ``display``.

    Raises
    ------
    DisplayError
        Without pygame, without a display, or when the screen is not ``width_px`` x ``height_px``.
    """

    def __init__(
        self, width_px: int, height_px: int, display: int = 0, title: str = "formation-projector"
    ) -> None:
        pygame = _pygame()
        self._pg: Any = pygame
        try:
            pygame.display.init()
            _check(pygame, width_px, height_px, display)
            self.surface = pygame.display.set_mode(
                (width_px, height_px), pygame.FULLSCREEN | pygame.NOFRAME, display=display
            )
        except (pygame.error, DisplayError) as ex:
            pygame.display.quit()
            if isinstance(ex, DisplayError):
                raise
            raise DisplayError(f"cannot open a full-screen window on display {display}: {ex}") from None
        pygame.display.set_caption(title)
        pygame.mouse.set_visible(False)
        self.size = (width_px, height_px)
        self.closed = False

    def show(self, frame_bgr: NDArray[np.uint8]) -> None:
        """Show one frame (H, W, 3) BGR uint8 and handle the window's events."""
        pg = self._pg
        rgb = np.ascontiguousarray(frame_bgr[:, :, ::-1].transpose(1, 0, 2))
        pg.surfarray.blit_array(self.surface, rgb)
        pg.display.flip()
        for ev in pg.event.get():
            if ev.type == pg.QUIT or (ev.type == pg.KEYDOWN and ev.key in (pg.K_ESCAPE, pg.K_q)):
                self.closed = True

    def pixels(self) -> NDArray[np.uint8]:
        """What the window shows now, (H, W, 3) BGR (tests)."""
        rgb = self._pg.surfarray.array3d(self.surface)
        return np.asarray(rgb.transpose(1, 0, 2)[:, :, ::-1])

    def close(self) -> None:
        self._pg.display.quit()
        self.closed = True
