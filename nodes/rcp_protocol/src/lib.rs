//! Robot Command Protocol (RCP): sans-IO parser of operator lines and encoder of replies, strategy requests and notifications.
