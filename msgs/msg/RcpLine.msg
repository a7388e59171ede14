# One line of the Robot Control Protocol dialogue, as the gateway received or sent it.
# A bag of this topic holds the whole operator-robot conversation.

uint8 DIRECTION_IN=0   # from the operator to the robot
uint8 DIRECTION_OUT=1  # from the robot to the operator

builtin_interfaces/Time stamp  # when the gateway read or wrote the line
uint32 session_id              # the operator connection the line belongs to
uint8 direction                # DIRECTION_IN or DIRECTION_OUT
uint64 command_id              # the RCP command id, 0 when the line has none
string profile                 # the RCP profile of the session
string text                    # the line itself, without the line terminator
