"""Labelling real photos: click on taxels (and on things that are not) to save cutouts.

Interactive: an OpenCV window per image; left click = taxel, right click = not a taxel,
middle click = thermal pad; ``n`` next image, ``u`` undo, ``q`` quit. Every click is saved at
once (``images/*.png`` and ``labels.csv``, the format ``skincal train`` reads). Headless (tests,
scripts, clicks made in another tool): ``apply_clicks`` with a CSV of ``image,u,v,label``.
"""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np

from skincal.errors import SkincalError

LABEL_COLUMNS = ["file", "label", "kind", "scene", "split", "u", "v"]
KIND_OF_LABEL = {"1": "taxel", "0": "other", "thermal": "thermal"}


class LabelStore:
    """Cutouts and ``labels.csv`` in ``out``, appended click by click."""

    def __init__(self, out: str | Path, size: int = 16):
        self.out = Path(out)
        self.size = size
        (self.out / "images").mkdir(parents=True, exist_ok=True)
        self.csv = self.out / "labels.csv"
        self.rows: list[dict] = []
        if self.csv.exists():
            from skincal.validate import csv_rows, read_text

            self.rows = [
                row for _, row in csv_rows(read_text(self.csv), self.csv, ("file", "label"))
            ]

    def add(self, image: np.ndarray, source: str, u: float, v: float, label: str) -> dict | None:
        import cv2

        if label not in KIND_OF_LABEL:
            raise SkincalError(f"label must be 1, 0 or thermal, got '{label}'", field="label")
        half = self.size / 2
        h, w = image.shape[:2]
        if u - half < 0 or v - half < 0 or u + half > w - 1 or v + half > h - 1:
            return None  # too close to the border for a whole cutout
        patch = cv2.getRectSubPix(image, (self.size, self.size), (float(u), float(v)))
        name = f"{Path(source).stem}_{len(self.rows):06d}.png"
        cv2.imwrite(str(self.out / "images" / name), patch[:, :, ::-1])
        row = {
            "file": f"images/{name}",
            "label": "1" if label == "1" else "0",
            "kind": KIND_OF_LABEL[label],
            "scene": Path(source).stem,
            "split": "train",
            "u": f"{u:.2f}",
            "v": f"{v:.2f}",
        }
        self.rows.append(row)
        self.save()
        return row

    def undo(self) -> None:
        if self.rows:
            row = self.rows.pop()
            (self.out / row["file"]).unlink(missing_ok=True)
            self.save()

    def save(self) -> None:
        import io

        from skincal.fileio import atomic_write_text

        buffer = io.StringIO()
        writer = csv.DictWriter(
            buffer, fieldnames=LABEL_COLUMNS, lineterminator="\n", extrasaction="ignore"
        )
        writer.writeheader()
        writer.writerows(self.rows)
        atomic_write_text(self.csv, buffer.getvalue())


def _read_rgb(path: Path) -> np.ndarray:
    from skincal.capture.images import read_image

    return read_image(path)[:, :, ::-1].copy()


def apply_clicks(images: list[Path], clicks_csv: Path, out: Path, size: int = 16) -> int:
    """Headless labelling: ``clicks_csv`` rows ``image,u,v,label`` (image = file name or path
    of one of ``images``). Returns the number of cutouts saved."""
    by_name = {Path(p).name: Path(p) for p in images}
    store = LabelStore(out, size)
    cache: dict[Path, np.ndarray] = {}
    saved = 0
    from skincal.validate import csv_rows, parse_number, read_text

    clicks = read_text(clicks_csv)
    for line, row in csv_rows(clicks, clicks_csv, ("image", "u", "v", "label")):
        path = by_name.get(Path(row["image"]).name)
        if path is None:
            raise SkincalError(
                f"image '{row['image']}' is not among the inputs",
                path=clicks_csv,
                line=line,
                field="image",
            )
        u, v = (parse_number(row[k], path=clicks_csv, field=k, line=line) for k in ("u", "v"))
        image = cache.setdefault(path, _read_rgb(path))
        if store.add(image, str(path), u, v, row["label"]) is not None:
            saved += 1
    return saved


def open_click_window(
    title: str, refusal: str, field: str | None = None
) -> None:  # pragma: no cover
    """Open the resizable OpenCV window ``title`` to click in; where OpenCV cannot show one (no
    display, or a build without GUI support), a ``SkincalError`` saying ``refusal`` about
    ``field``."""
    import cv2

    try:
        cv2.namedWindow(title, cv2.WINDOW_NORMAL)
    except cv2.error as exc:
        raise SkincalError(refusal, field=field) from exc


def label_interactively(images: list[Path], out: Path, size: int = 16) -> int:  # pragma: no cover
    """The click loop (needs a display and an OpenCV build with GUI support)."""
    import cv2

    store = LabelStore(out, size)
    start = len(store.rows)
    window = "skincal label: left taxel, right other, middle thermal; n next, u undo, q quit"
    open_click_window(
        window,
        "interactive labelling needs a display and opencv-python with GUI "
        "support; use --clicks FILE.csv to label headless",
    )
    for path in images:
        image = _read_rgb(path)
        shown = np.ascontiguousarray(image[:, :, ::-1].copy())

        def on_mouse(event, x, y, flags, param, image=image, path=path, shown=shown):
            label = {
                cv2.EVENT_LBUTTONDOWN: "1",
                cv2.EVENT_RBUTTONDOWN: "0",
                cv2.EVENT_MBUTTONDOWN: "thermal",
            }.get(event)
            if label and store.add(image, str(path), float(x), float(y), label):
                colour = {"1": (0, 255, 0), "0": (0, 0, 255), "thermal": (0, 140, 255)}[label]
                cv2.circle(shown, (x, y), 4, colour, 1)

        cv2.setMouseCallback(window, on_mouse)
        while True:
            cv2.imshow(window, shown)
            key = cv2.waitKey(30) & 0xFF
            if key == ord("u"):
                store.undo()
            elif key in (ord("n"), ord("q")):
                break
        if key == ord("q"):
            break
    cv2.destroyAllWindows()
    return len(store.rows) - start
