"""Labelled images for training the Faster R-CNN detector, resized to the model's input.

  from_mot_sequence   MOTChallenge gt boxes (bodies) with frames from `img1/` or a video
  from_crowdhuman     CrowdHuman `.odgt` annotations (head, full-body boxes) + image folder
  from_annotations    a folder of images with boxes in a CSV (`image,x,y,w,h,class`) or a
                      JSON file ({"image.jpg": [{"box": [x, y, w, h], "class": "body"}, ...]})

Classes are the chapter's: 1 head, 2 shoulder (head and shoulders), 3 body (complete body).
Where a source has bodies only (MOTChallenge; a CSV/JSON without heads and shoulders), the
head and shoulder boxes are *derived* from the body box by `derive_parts` (average human
proportions, not annotations). CrowdHuman's head boxes are real; its shoulder boxes are
derived from the head box (`shoulders_from_head`).
"""

from __future__ import annotations

import csv
import dataclasses
import json
from pathlib import Path

import cv2
import numpy as np

from mptjax.errors import UserError
from mptjax.io import mot
from mptjax.io.frames import FrameSource, FrameSourceError

CLASS_IDS = {"head": 1, "shoulder": 2, "body": 3}

# Average proportions of a standing adult, relative to body height h (top-aligned, centred):
# head 0.13 h wide x 0.15 h tall; head and shoulders 0.30 h wide x 0.30 h tall.
HEAD_SIZE = (0.13, 0.15)
SHOULDER_SIZE = (0.30, 0.30)


class AnnotationError(UserError, ValueError):
    """A malformed annotation file; the message names file, line and field."""


@dataclasses.dataclass(frozen=True)
class DetectionData:
    """N images at the model's input size with up to G boxes each (padded).

    images [N, H, W, 3] uint8 RGB; boxes [N, G, 4] px yxyx in the resized image;
    classes [N, G] int (1 head, 2 shoulder, 3 body; 0 padding); valid [N, G] bool.
    """

    images: np.ndarray
    boxes: np.ndarray
    classes: np.ndarray
    valid: np.ndarray

    def __len__(self) -> int:
        return len(self.images)


def derive_parts(body_tlwh: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Body boxes [N, 4] tlwh -> (head [N, 4], shoulder [N, 4]) tlwh, kept inside the body box."""
    x, y, w, h = body_tlwh.T
    cx = x + w / 2

    def part(size):
        pw, ph = np.minimum(size[0] * h, w), size[1] * h
        return np.stack([cx - pw / 2, y, pw, ph], axis=1)

    return part(HEAD_SIZE), part(SHOULDER_SIZE)


def shoulders_from_head(head_tlwh: np.ndarray) -> np.ndarray:
    """Head boxes [N, 4] tlwh -> head-and-shoulder boxes: 2.3 heads wide, 2 heads tall, top-aligned."""
    x, y, w, h = head_tlwh.T
    sw = 2.3 * w
    return np.stack([x + w / 2 - sw / 2, y, sw, 2.0 * h], axis=1)


def _tlwh_to_yxyx(tlwh):
    return np.stack([tlwh[:, 1], tlwh[:, 0], tlwh[:, 1] + tlwh[:, 3], tlwh[:, 0] + tlwh[:, 2]], axis=1)


def pack(images: list[np.ndarray], labelled: list[tuple[np.ndarray, np.ndarray]], input_size: tuple[int, int],
         max_boxes: int, rgb: bool = False) -> DetectionData:
    """Resizes images (BGR unless `rgb`) to input_size (h, w) and their boxes ((tlwh [n, 4] in
    the original pixels, class ids [n]) each) with them; pads to `max_boxes` per image."""
    h, w = input_size
    out_images = np.zeros((len(images), h, w, 3), np.uint8)
    boxes = np.zeros((len(images), max_boxes, 4), np.float32)
    classes = np.zeros((len(images), max_boxes), np.int32)
    for i, (image, (tlwh, ids)) in enumerate(zip(images, labelled, strict=True)):
        resized = cv2.resize(image, (w, h), interpolation=cv2.INTER_AREA)
        out_images[i] = resized if rgb else resized[..., ::-1]
        if len(tlwh) > max_boxes:
            raise AnnotationError(f"image {i}: {len(tlwh)} boxes, more than max_boxes={max_boxes}")
        scale = np.asarray([h / image.shape[0], w / image.shape[1]] * 2, np.float32)
        boxes[i, : len(tlwh)] = _tlwh_to_yxyx(np.asarray(tlwh, np.float32)) * scale
        classes[i, : len(tlwh)] = ids
    return DetectionData(out_images, boxes, classes, classes > 0)


def with_parts(body_tlwh: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Body boxes -> (all boxes [3n, 4] tlwh: heads, shoulders, bodies; class ids [3n])."""
    head, shoulder = derive_parts(body_tlwh)
    ids = np.repeat([CLASS_IDS["head"], CLASS_IDS["shoulder"], CLASS_IDS["body"]], len(body_tlwh))
    return np.concatenate([head, shoulder, body_tlwh]), ids


def from_mot_sequence(source: FrameSource, gt_path: Path, first: int, last: int, input_size: tuple[int, int],
                      max_boxes: int = 64, min_height: float = 10.0) -> DetectionData:
    """Frames first..last with their gt bodies (flag != 0) plus derived heads and shoulders."""
    gt = mot.read_ground_truth(gt_path)
    gt = gt[(gt[:, 6] != 0) & (gt[:, 5] >= min_height)]
    images, labelled = [], []
    for number, image in source.frames(first, last):
        images.append(image)
        labelled.append(with_parts(gt[gt[:, 0] == number, 2:6]))
    if not images:
        raise FrameSourceError(f"{source.name}: no frames in {first}-{last}")
    return pack(images, labelled, input_size, max_boxes)


def _read_image(path: Path) -> np.ndarray:
    image = cv2.imread(str(path), cv2.IMREAD_COLOR)
    if image is None:
        raise FrameSourceError(f"{path}: not a readable image")
    return image


def _box(values, where: str) -> list[float]:
    try:
        box = [float(v) for v in values]
    except (TypeError, ValueError):
        raise AnnotationError(f"{where}: box {values!r} is not four numbers") from None
    if len(box) != 4 or not all(np.isfinite(box)) or box[2] <= 0 or box[3] <= 0:
        raise AnnotationError(f"{where}: box {values!r}: need x, y, w > 0, h > 0 (finite)")
    return box


def from_crowdhuman(odgt: Path, image_dir: Path, input_size: tuple[int, int], max_boxes: int = 200,
                    limit: int | None = None) -> DetectionData:
    """CrowdHuman: per `person` box, hbox -> head, fbox -> body, shoulders from the head box.

    Boxes with `extra.ignore` (crowds, reflections) and the `mask` tag are left out; a head
    marked `head_attr.ignore` keeps its body but loses head and shoulders.
    """
    images, labelled = [], []
    for number, line in enumerate(Path(odgt).read_text().splitlines(), 1):
        if limit is not None and len(images) >= limit:
            break
        where = f"{odgt}:{number}"
        try:
            record = json.loads(line)
            name, people = record["ID"], record["gtboxes"]
        except (ValueError, KeyError, TypeError):
            raise AnnotationError(f"{where}: not a CrowdHuman record (JSON with ID and gtboxes)") from None
        tlwh, ids = [], []
        for person in people:
            if person.get("tag") != "person" or person.get("extra", {}).get("ignore", 0):
                continue
            tlwh.append(_box(person.get("fbox"), f"{where} fbox")), ids.append(CLASS_IDS["body"])
            if "hbox" in person and not person.get("head_attr", {}).get("ignore", 0):
                head = _box(person["hbox"], f"{where} hbox")
                tlwh += [head, list(shoulders_from_head(np.asarray([head]))[0])]
                ids += [CLASS_IDS["head"], CLASS_IDS["shoulder"]]
        images.append(_read_image(Path(image_dir) / f"{name}.jpg"))
        labelled.append((np.asarray(tlwh, np.float32).reshape(-1, 4), np.asarray(ids, np.int32)))
    if not images:
        raise AnnotationError(f"{odgt}: no records")
    return pack(images, labelled, input_size, max_boxes)


def _parse_annotations(path: Path) -> dict[str, list[tuple[list[float], str]]]:
    """CSV `image,x,y,w,h,class` (header line optional) or JSON -> {image: [(tlwh, class)]}."""
    out: dict[str, list[tuple[list[float], str]]] = {}
    if path.suffix.lower() == ".json":
        try:
            data = json.loads(path.read_text())
        except ValueError as error:
            raise AnnotationError(f"{path}: not JSON ({error})") from None
        if not isinstance(data, dict):
            raise AnnotationError(f"{path}: expected {{image: [{{box, class}}, ...]}}")
        for name, items in data.items():
            for k, item in enumerate(items):
                where = f"{path}: {name}[{k}]"
                if not isinstance(item, dict) or "box" not in item:
                    raise AnnotationError(f"{where}: expected {{\"box\": [x, y, w, h], \"class\": ...}}")
                out.setdefault(name, []).append((_box(item["box"], where), str(item.get("class", "body"))))
            out.setdefault(name, [])
        return out
    with open(path, newline="") as f:
        for number, row in enumerate(csv.reader(f), 1):
            if not row or (number == 1 and row[0].strip().lower() == "image"):
                continue
            where = f"{path}:{number}"
            if len(row) != 6:
                raise AnnotationError(f"{where}: {len(row)} fields, expected image,x,y,w,h,class")
            out.setdefault(row[0].strip(), []).append((_box(row[1:5], where), row[5].strip()))
    return out


def from_annotations(path: Path, image_dir: Path, input_size: tuple[int, int], max_boxes: int = 64) -> DetectionData:
    """Images of `image_dir` with boxes from a CSV or JSON file (see the module docstring).

    If the file names no head or shoulder at all, they are derived from the bodies.
    """
    table = _parse_annotations(Path(path))
    names = {c for items in table.values() for _, c in items}
    unknown = names - set(CLASS_IDS)
    if unknown:
        raise AnnotationError(f"{path}: unknown class(es) {sorted(unknown)}; use {sorted(CLASS_IDS)}")
    derive = not names & {"head", "shoulder"}
    images, labelled = [], []
    for name, items in sorted(table.items()):
        tlwh = np.asarray([b for b, _ in items], np.float32).reshape(-1, 4)
        ids = np.asarray([CLASS_IDS[c] for _, c in items], np.int32)
        images.append(_read_image(Path(image_dir) / name))
        labelled.append(with_parts(tlwh[ids == CLASS_IDS["body"]]) if derive else (tlwh, ids))
    if not images:
        raise AnnotationError(f"{path}: no images listed")
    return pack(images, labelled, input_size, max_boxes)


def concatenate(parts: list[DetectionData]) -> DetectionData:
    """One dataset of several (padded to the largest box count)."""
    g = max(p.boxes.shape[1] for p in parts)

    def pad(a, fill=0):
        return np.pad(a, [(0, 0), (0, g - a.shape[1])] + [(0, 0)] * (a.ndim - 2), constant_values=fill)

    return DetectionData(np.concatenate([p.images for p in parts]), np.concatenate([pad(p.boxes) for p in parts]),
                         np.concatenate([pad(p.classes) for p in parts]), np.concatenate([pad(p.valid) for p in parts]))
