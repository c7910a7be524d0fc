"""famcli's plumbing, shared by every layer and knowing no domain (docs/architecture.md §2).

``errors`` (the exception types and their exit codes), ``limits`` (size and memory caps), ``paths`` (the path
policy: links resolved before any inside-the-folder check),
``progress`` (stderr: progress, warnings, quiet mode), ``atomic`` (outputs that appear whole or not
at all), ``provenance`` (run.json), ``npzfile`` (``.npz`` files with a JSON header), ``blas`` and
``threads`` (thread pools).
"""
