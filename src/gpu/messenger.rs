//! The validation layer's messages: the debug messenger's callback and the log it fills,
//! which the context keeps alive until after the messenger and the instance are destroyed.

use std::{
    ffi::c_void,
    sync::{Arc, Mutex},
};

use ash::vk;

/// Warnings and errors the validation layer reported, collected by the debug messenger.
#[derive(Debug, Default)]
pub struct ValidationLog {
    messages: Mutex<Vec<String>>,
}

impl ValidationLog {
    /// Every warning and error so far, oldest first.
    pub fn messages(&self) -> Vec<String> {
        match self.messages.lock() {
            Ok(messages) => messages.clone(),
            Err(poisoned) => poisoned.into_inner().clone(),
        }
    }

    pub(crate) fn push(&self, message: String) {
        match self.messages.lock() {
            Ok(mut messages) => messages.push(message),
            Err(poisoned) => poisoned.into_inner().push(message),
        }
    }
}

pub(crate) struct Messenger {
    pub(crate) loader: ash::ext::debug_utils::Instance,
    pub(crate) raw: vk::DebugUtilsMessengerEXT,
}

/// Keeps warnings and errors from the validation layer in the [`ValidationLog`].
unsafe extern "system" fn on_validation_message(
    severity: vk::DebugUtilsMessageSeverityFlagsEXT,
    _types: vk::DebugUtilsMessageTypeFlagsEXT,
    data: *const vk::DebugUtilsMessengerCallbackDataEXT<'_>,
    user_data: *mut c_void,
) -> vk::Bool32 {
    if user_data.is_null() || data.is_null() {
        return vk::FALSE;
    }
    // SAFETY: user_data is the `Arc<ValidationLog>` pointer given at creation; the context keeps
    // that Arc alive until after the messenger and the instance are destroyed.
    let log = unsafe { &*(user_data as *const ValidationLog) };
    // SAFETY: the layer passes a valid callback-data struct for the duration of the call.
    let message = unsafe { (*data).message_as_c_str() }
        .map(|m| m.to_string_lossy().into_owned())
        .unwrap_or_default();
    let level = if severity.contains(vk::DebugUtilsMessageSeverityFlagsEXT::ERROR) {
        "error"
    } else {
        "warning"
    };
    log.push(format!("[{level}] {message}"));
    vk::FALSE
}

pub(crate) fn messenger_desc(
    log: &Arc<ValidationLog>,
) -> vk::DebugUtilsMessengerCreateInfoEXT<'static> {
    vk::DebugUtilsMessengerCreateInfoEXT::default()
        .message_severity(
            vk::DebugUtilsMessageSeverityFlagsEXT::WARNING
                | vk::DebugUtilsMessageSeverityFlagsEXT::ERROR,
        )
        .message_type(
            vk::DebugUtilsMessageTypeFlagsEXT::GENERAL
                | vk::DebugUtilsMessageTypeFlagsEXT::VALIDATION
                | vk::DebugUtilsMessageTypeFlagsEXT::PERFORMANCE,
        )
        .pfn_user_callback(Some(on_validation_message))
        .user_data(Arc::as_ptr(log) as *mut c_void)
}
