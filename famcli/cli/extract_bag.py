"""``famcli extract bag``: an image topic of ROS 1/ROS 2 bags (with poses) → dataset."""

from __future__ import annotations

import time
from pathlib import Path

import click

from famcli.cli.options import (
    InputPath,
    deprecated,
    end_option,
    every_option,
    follow_symlinks_option,
    gray_option,
    json_option,
    jpeg_option,
    max_pixels_option,
    overwrite_option,
    size_option,
    start_option,
)
from famcli.infra.errors import InputError

__all__ = ["bag"]


@click.command("bag")
@click.argument("bags", nargs=-1, required=True, type=InputPath())
@click.option("-o", "--output", "output", type=click.Path(path_type=Path, readable=False), metavar="DIR",
              help="Dataset folder to write.")  # not output_option: optional with --list
@click.option("--list", "list_only", is_flag=True, help="List the bag's topics, types and counts, and stop.")
@json_option
@click.option("--topic", help="Image topic (sensor_msgs/Image or CompressedImage).")
@click.option("--pose-topic", help="Pose topic (PoseStamped, Odometry, TransformStamped or TFMessage).")
@click.option("--child-frame", help="Child frame of the transform to use (TF topics).")
@every_option
@size_option()
@gray_option
@start_option
@end_option
@jpeg_option
@max_pixels_option
@follow_symlinks_option
@overwrite_option
@deprecated("--format", "--jpeg", "jpeg", "extract bag", convert=lambda fmt: fmt == "jpg",
            type=click.Choice(["png", "jpg"]))
def bag(bags, output, list_only, as_json, topic, pose_topic, child_frame, every, size, gray, start_s, end_s, jpeg,
        max_pixels, follow_symlinks, overwrite):
    """Extract the images of TOPIC from ROS 1 .bag files or ROS 2 bag folders into a dataset.

    \b
    famcli extract bag --list run.bag
    famcli extract bag run.bag -o route --topic /camera/image --pose-topic /odom
    """
    from famcli.sources import bag as src

    if as_json and not list_only:
        raise click.UsageError("--json goes with --list (the topics table)", ctx=click.get_current_context())
    from famcli.cli.output import check_stdout, echo_json, echo_text

    if list_only:
        check_stdout()
    if list_only and as_json:
        echo_json([{"bag": str(path), "topic": t.topic, "type": t.msgtype, "count": t.count,
                    "kind": "image" if t.is_image else "pose" if t.is_pose else None}
                   for path in bags for t in src.list_topics(path, follow_symlinks)])
        return
    if list_only:
        for path in bags:
            echo_text(_topics_table(path, src.list_topics(path, follow_symlinks)))
        return
    if output is None:
        raise InputError("missing option -o/--output (or use --list)")
    from famcli.infra.atomic import check_output

    check_output(output, overwrite, inputs=bags)
    if size is not None and size[1] is not None:
        from famcli.infra.limits import check_frame_size

        check_frame_size(size[0], size[1], max_pixels)
    if not topic:
        topic = _only_image_topic(src, bags, follow_symlinks)
    if start_s is not None and end_s is not None and end_s <= start_s:
        raise InputError(f"--end ({end_s}) must be after --start ({start_s})")
    t0 = time.perf_counter()
    stats = src.extract_bag(bags, output, topic, pose_topic=pose_topic, child_frame=child_frame, every=every,
                            size=size, gray=gray, start_s=start_s, end_s=end_s, overwrite=overwrite,
                            image_format="jpg" if jpeg else "png", follow_symlinks=follow_symlinks)
    from famcli.infra.progress import info

    info(f"wrote {stats['frames']} frames from {', '.join(stats['sequences'])} to {output} "
         f"in {time.perf_counter() - t0:.1f} s")


def _topics_table(path: Path, topics) -> str:
    """``extract bag --list``'s table of one bag: its path, then topic, type, count and kind (image or pose)."""
    width = max([len("topic")] + [len(t.topic) for t in topics])
    twidth = max([len("type")] + [len(t.msgtype) for t in topics])
    lines = [f"{path}", f"  {'topic':<{width}}  {'type':<{twidth}}  {'count':>7}  kind"]
    for t in topics:
        kind = "image" if t.is_image else "pose" if t.is_pose else ""
        lines.append(f"  {t.topic:<{width}}  {t.msgtype:<{twidth}}  {t.count:>7}  {kind}".rstrip())
    return "\n".join(lines)


def _only_image_topic(src, bags, follow_symlinks: bool) -> str:
    """The image topic of BAGS when they have exactly one (said in a note); otherwise an error listing them."""
    from famcli.infra.progress import info

    listed = [t for path in bags for t in src.list_topics(path, follow_symlinks)]
    topics = sorted({t.topic for t in listed if t.is_image})
    if not topics:  # said as extract_bag says it for a --topic, not as a missing option
        others = ", ".join(sorted({f"{t.topic} ({t.msgtype})" for t in listed})) or "none"
        raise InputError(f"{', '.join(str(b) for b in bags)} {'has' if len(bags) == 1 else 'have'} no image topics "
                         f"(sensor_msgs/Image or CompressedImage): nothing to extract; topics: {others}")
    if len(topics) != 1:
        raise InputError(f"missing option --topic; image topics: {', '.join(topics)}")
    info(f"using image topic {topics[0]}, the only one in the bag{'s' * (len(bags) > 1)}")
    return topics[0]
