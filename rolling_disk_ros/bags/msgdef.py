"""
Message types from the definitions a bag embeds (ros2msg text, as ``ros2 bag`` stores them).

A rosbag2 connection carries its type's definition followed by those of its dependencies,
separated by a line of 80 ``=`` and headed ``MSG: package/Name``. Parsing them lets a bag of
custom messages decode without their package installed.
"""

from typing import Dict

from rosbags.typesys import get_types_from_msg

#: Separator between the definitions of a type and its dependencies in a ros2msg msgdef.
MSGDEF_SEPARATOR = '=' * 80 + '\n'


def types_from_msgdef(msgtype: str, msgdef: str) -> Dict[str, object]:
    """
    Return the rosbags type definitions of ``msgtype`` and its dependencies, by name.

    Raises
    ------
    Exception
        Whatever rosbags raises for a definition it cannot parse.

    """
    parts = msgdef.split(MSGDEF_SEPARATOR)
    types = dict(get_types_from_msg(parts[0], msgtype))
    for part in parts[1:]:
        header, _, body = part.partition('\n')
        name = header.removeprefix('MSG: ').strip()
        if '/msg/' not in name:
            name = name.replace('/', '/msg/', 1)
        types.update(get_types_from_msg(body, name))
    return types
