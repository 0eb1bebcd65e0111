"""The nbgrader configuration every server of the course reads, students' and instructor's:
``/etc/jupyter/nbgrader_config.py`` in the image the Hub spawns (docs/course.md). tests/hub runs
the round trip with this file, its exchange moved into the test's folder.
"""

c = get_config()  # noqa: F821 - defined by traitlets when it loads this file
c.CourseDirectory.course_id = "pbpf-lab"
# Shared by every server (a volume mounted in each), world-writable with the sticky bit:
#   mkdir -p /srv/nbgrader/exchange && chmod 1777 /srv/nbgrader/exchange
c.Exchange.root = "/srv/nbgrader/exchange"
