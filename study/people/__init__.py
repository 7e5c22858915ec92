"""The people of a scene: their track on a time grid, their figure and its posing.

A library shared by the stimuli stage (the people of the 2D and VR clips, from the
schedules) and the robot stage (the people of the evaluation scenario):

* :mod:`study.people.track` -- :class:`PeopleTrack` and the action codes,
* :mod:`study.people.pose` -- :func:`pose_people`, the figures' joint angles,
* :mod:`study.people.figure` -- the figure's MJCF (``assets/person.xml``) and :func:`attach_people`.
"""

from study._lazy import lazy_exports

# Public names and where they live, imported on first use (study/_lazy.py).
_EXPORTS = {
    "ACTION_CODES": "study.people.track",
    "ACTION_NAMES": "study.people.track",
    "PERSON_JOINTS": "study.people.pose",
    "PeopleTrack": "study.people.track",
    "PersonPoses": "study.people.pose",
    "attach_people": "study.people.figure",
    "person_path": "study.people.figure",
    "pose_people": "study.people.pose",
}
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
__all__ = sorted(_EXPORTS)
