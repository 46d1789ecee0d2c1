"""The stand detection of a cloud file shared by ``sylva detect``, ``sylva demo --cloud`` and
the console: one request (file_detection_request) and one call (detect_file), so a file gets
the same trees whichever of them detects it."""
from . import perception
from .mapping_job import read_config_file

#: Points of the cloud the profile's pass keeps for ``sylva detect``'s top view: enough for a
#: picture at 120 dpi (about 10 MB of coordinates), and the same for every caller, so the
#: request does not differ between them.
PICTURE_MAX_POINTS = 400000


def file_detection_request(sensor="auto", config_path=None):
    """The sylva.perception.StandDetectionRequest of ``sylva detect CLOUD [--sensor SENSOR]
    [--config YAML]``: `sensor` "auto" (judged from the cloud's profile), "als", "mls" or
    "tls"; `config_path` a YAML of StandDetectorConfig keys that override the parameters
    chosen from the cloud (None: none); the profile's pass keeps PICTURE_MAX_POINTS points
    for the picture. OSError when `config_path` is not a file; ValueError for an unknown
    sensor."""
    request = perception.StandDetectionRequest()
    request.picture_max_points = PICTURE_MAX_POINTS
    request.setup = perception.StandSetupRequest(sensor)
    if config_path:
        request.config_yaml = read_config_file(config_path)
        request.config_source = config_path
    return request


def detect_file(path, request=None):
    """sylva.perception.profile_and_detect_file on the cloud file `path` with `request` (None:
    file_detection_request(), what ``sylva detect PATH`` asks for without options): the
    ProfiledStandDetection (profile, parameters chosen and why, trees, warnings, picture).
    OSError for a bad file."""
    return perception.profile_and_detect_file(path, file_detection_request() if request is None else request)
