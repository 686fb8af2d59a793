"""The CiA 402 power state machine: statusword decoding, controlword commands, paths.

Pure functions and tables shared by the adapter (master side) and the simulated drive.
Transition numbers are those of CiA 402 / IEC 61800-7-201 figure "state machine":

====  ===========================  ===========================  ======================
 no   from                         to                           trigger
====  ===========================  ===========================  ======================
  0   (start)                      NOT READY TO SWITCH ON       power on (automatic)
  1   NOT READY TO SWITCH ON       SWITCH ON DISABLED           self test done (auto)
  2   SWITCH ON DISABLED           READY TO SWITCH ON           shutdown 0x06
  3   READY TO SWITCH ON           SWITCHED ON                  switch on 0x07
  4   SWITCHED ON                  OPERATION ENABLED            enable operation 0x0F
  5   OPERATION ENABLED            SWITCHED ON                  disable operation 0x07
  6   SWITCHED ON                  READY TO SWITCH ON           shutdown 0x06
  7   READY TO SWITCH ON           SWITCH ON DISABLED           disable voltage / quick stop
  8   OPERATION ENABLED            READY TO SWITCH ON           shutdown 0x06
  9   OPERATION ENABLED            SWITCH ON DISABLED           disable voltage 0x00
 10   SWITCHED ON                  SWITCH ON DISABLED           disable voltage / quick stop
 11   OPERATION ENABLED            QUICK STOP ACTIVE            quick stop 0x02
 12   QUICK STOP ACTIVE            SWITCH ON DISABLED           stop done (option 2) / 0x00
 13   (any, fault occurs)          FAULT REACTION ACTIVE        fault (automatic)
 14   FAULT REACTION ACTIVE        FAULT                        reaction done (automatic)
 15   FAULT                        SWITCH ON DISABLED           fault reset 0x80 (rising)
 16   QUICK STOP ACTIVE            OPERATION ENABLED            enable operation 0x0F
====  ===========================  ===========================  ======================
"""
from __future__ import annotations

NOT_READY_TO_SWITCH_ON = "NOT READY TO SWITCH ON"
SWITCH_ON_DISABLED = "SWITCH ON DISABLED"
READY_TO_SWITCH_ON = "READY TO SWITCH ON"
SWITCHED_ON = "SWITCHED ON"
OPERATION_ENABLED = "OPERATION ENABLED"
QUICK_STOP_ACTIVE = "QUICK STOP ACTIVE"
FAULT_REACTION_ACTIVE = "FAULT REACTION ACTIVE"
FAULT = "FAULT"

#: (mask, value, state) in the order they must be tested
_STATUS = (
    (0x4F, 0x00, NOT_READY_TO_SWITCH_ON),
    (0x4F, 0x40, SWITCH_ON_DISABLED),
    (0x6F, 0x21, READY_TO_SWITCH_ON),
    (0x6F, 0x23, SWITCHED_ON),
    (0x6F, 0x27, OPERATION_ENABLED),
    (0x6F, 0x07, QUICK_STOP_ACTIVE),
    (0x4F, 0x0F, FAULT_REACTION_ACTIVE),
    (0x4F, 0x08, FAULT),
)
#: statusword bits 0-6 of each state (quick-stop bit 5 set where the state defines it)
STATUS_BITS = {
    NOT_READY_TO_SWITCH_ON: 0x00, SWITCH_ON_DISABLED: 0x40, READY_TO_SWITCH_ON: 0x21,
    SWITCHED_ON: 0x23, OPERATION_ENABLED: 0x27, QUICK_STOP_ACTIVE: 0x07,
    FAULT_REACTION_ACTIVE: 0x0F, FAULT: 0x08,
}
SW_VOLTAGE_ENABLED = 1 << 4
SW_WARNING = 1 << 7
SW_REMOTE = 1 << 9
SW_TARGET_REACHED = 1 << 10
SW_FOLLOWING = 1 << 12          # CSP: drive follows the command value
SW_FOLLOWING_ERROR = 1 << 13

#: controlword commands (bits 0-3 and 7)
CW_SHUTDOWN = 0x0006
CW_SWITCH_ON = 0x0007
CW_ENABLE_OPERATION = 0x000F
CW_DISABLE_OPERATION = 0x0007
CW_DISABLE_VOLTAGE = 0x0000
CW_QUICK_STOP = 0x0002
CW_FAULT_RESET = 0x0080

#: modes of operation (0x6060)
MODE_INTERPOLATED_POSITION = 7
MODE_CYCLIC_SYNC_POSITION = 8

#: the commanded transitions: (from, command) -> (to, transition number)
COMMANDED = {
    (SWITCH_ON_DISABLED, "shutdown"): (READY_TO_SWITCH_ON, 2),
    (READY_TO_SWITCH_ON, "switch_on"): (SWITCHED_ON, 3),
    (SWITCHED_ON, "enable_operation"): (OPERATION_ENABLED, 4),
    (OPERATION_ENABLED, "disable_operation"): (SWITCHED_ON, 5),
    (SWITCHED_ON, "shutdown"): (READY_TO_SWITCH_ON, 6),
    (READY_TO_SWITCH_ON, "disable_voltage"): (SWITCH_ON_DISABLED, 7),
    (READY_TO_SWITCH_ON, "quick_stop"): (SWITCH_ON_DISABLED, 7),
    (OPERATION_ENABLED, "shutdown"): (READY_TO_SWITCH_ON, 8),
    (OPERATION_ENABLED, "disable_voltage"): (SWITCH_ON_DISABLED, 9),
    (SWITCHED_ON, "disable_voltage"): (SWITCH_ON_DISABLED, 10),
    (SWITCHED_ON, "quick_stop"): (SWITCH_ON_DISABLED, 10),
    (OPERATION_ENABLED, "quick_stop"): (QUICK_STOP_ACTIVE, 11),
    (QUICK_STOP_ACTIVE, "disable_voltage"): (SWITCH_ON_DISABLED, 12),
    (FAULT, "fault_reset"): (SWITCH_ON_DISABLED, 15),
    (QUICK_STOP_ACTIVE, "enable_operation"): (OPERATION_ENABLED, 16),
}
COMMAND_WORDS = {
    "shutdown": CW_SHUTDOWN, "switch_on": CW_SWITCH_ON,
    "enable_operation": CW_ENABLE_OPERATION, "disable_operation": CW_DISABLE_OPERATION,
    "disable_voltage": CW_DISABLE_VOLTAGE, "quick_stop": CW_QUICK_STOP,
    "fault_reset": CW_FAULT_RESET,
}

#: the command sequence that brings each state to OPERATION ENABLED
PATH_TO_ENABLED = {
    SWITCH_ON_DISABLED: ("shutdown", "switch_on", "enable_operation"),
    READY_TO_SWITCH_ON: ("switch_on", "enable_operation"),
    SWITCHED_ON: ("enable_operation",),
    QUICK_STOP_ACTIVE: ("enable_operation",),
    FAULT: ("fault_reset", "shutdown", "switch_on", "enable_operation"),
    OPERATION_ENABLED: (),
}
#: states in which the motor produces no commanded motion
SAFE_STATES = (SWITCH_ON_DISABLED, READY_TO_SWITCH_ON, SWITCHED_ON, FAULT,
               NOT_READY_TO_SWITCH_ON)


def decode_statusword(sw: int) -> str:
    """The CiA 402 state encoded in a statusword.

    >>> decode_statusword(0x0637)
    'OPERATION ENABLED'
    >>> decode_statusword(0x0218)
    'FAULT'
    """
    for mask, value, state in _STATUS:
        if sw & mask == value:
            return state
    return f"UNKNOWN (0x{sw:04X})"


def describe_statusword(sw: int) -> str:
    """A readable line: hex value, state and set flag bits."""
    flags = [name for bit, name in ((SW_VOLTAGE_ENABLED, "voltage enabled"),
                                    (SW_WARNING, "warning"), (SW_REMOTE, "remote"),
                                    (SW_TARGET_REACHED, "target reached"),
                                    (SW_FOLLOWING, "following command"),
                                    (SW_FOLLOWING_ERROR, "following error")) if sw & bit]
    return f"statusword 0x{sw:04X} ({decode_statusword(sw)}" + (
        f"; {', '.join(flags)})" if flags else ")")


def command_of_controlword(cw: int, cw_prev: int = 0) -> str | None:
    """The state-machine command a controlword carries (bits 0-3, 7), or None.

    A fault reset is the rising edge of bit 7.
    """
    if cw & 0x80 and not cw_prev & 0x80:
        return "fault_reset"
    if cw & 0x02 == 0:
        return "disable_voltage"
    if cw & 0x06 == 0x02:
        return "quick_stop"
    if cw & 0x0F == 0x06 or cw & 0x07 == 0x06:
        return "shutdown"
    if cw & 0x0F == 0x07:
        return "switch_on"         # also "disable operation" from OPERATION ENABLED
    if cw & 0x0F == 0x0F:
        return "enable_operation"
    return None


def next_state(state: str, command: str) -> tuple[str, int] | None:
    """(new state, transition number) for a command in a state, or None if the command
    does nothing there. ``switch_on`` in OPERATION ENABLED is *disable operation* (5);
    ``enable_operation`` in READY TO SWITCH ON is 3 then 4 (returned as the first)."""
    if state == OPERATION_ENABLED and command == "switch_on":
        command = "disable_operation"
    if state == READY_TO_SWITCH_ON and command == "enable_operation":
        command = "switch_on"
    return COMMANDED.get((state, command))
