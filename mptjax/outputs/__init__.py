"""What a run writes: ``sinks`` (the result files and the ``--export`` formats, one seam),
``video`` (the annotated video: boxes, IDs, trails, legends) and ``target`` (the followed
person's trajectory, for ``--target`` and the viewer's exports)."""
