/* The robot's guard against peers' XTypes types (Cyclone DDS 0.10.x).
 *
 * Debian 12's libddsc 0.10.2 crashes (SIGSEGV in ddsi_xt_type_init_impl) while it adds
 * the type objects of a TypeLookup reply to its type library, when a type there has
 * the ROS type name of a robot topic but another definition containing a sequence
 * (for example {std_msgs Header header; sequence<uint8> blob}). Any participant on the
 * domain can cause such a reply: by announcing that type itself (the robot then asks
 * for it), or by being asked for it by a third participant (replies are sent to every
 * participant, and libddsc keeps the type of every remote endpoint in its library).
 *
 * The robot needs no remote type: its topic descriptors are generated without type
 * information (NO_TYPE_INFO in apps/CMakeLists.txt), so its readers and writers match
 * by type name (XTypes 7.6.3.4.2, q_qosmatch.c), as ROS 2 endpoints do, and it never
 * sends a type lookup request. So it drops every reply unread. libddsc calls
 * ddsi_tl_handle_reply through its PLT (an exported symbol, see
 * `objdump -R libddsc.so.0debian`), and this definition in the executable takes its
 * place for the whole process: the faulty path is unreachable. Requests from peers are
 * still answered by the library, from a type library in which no type is resolved: the
 * answer is empty.
 *
 * The same way, ddsi_type_ref_proxy (through the PLT too) leaves every remote endpoint
 * without a type: the type identifiers a peer announces in discovery never enter the
 * type library. Its callers accept that (ddsi_proxy_endpoint.c: the type pair then has no
 * identifier, and unreg/unref take NULL), matching then goes by type name, and libddsc
 * never builds a type from a peer's identifiers (ddsi_type_new, which a crafted
 * discovery message could reach with an identifier that is not a hash). The type library
 * stays empty, so even a reply that got through would find nothing to add.
 *
 * A Cyclone DDS built without type discovery (-DENABLE_TYPE_DISCOVERY=OFF) has no such
 * path; this file then defines nothing. */
#include <stdint.h>

#include "dds/dds.h" /* first: the ddsi headers rely on what it includes */

static uint64_t replies_dropped; /* updated and read with __atomic builtins */

uint64_t formation_dds_type_replies_dropped(void) {
  return __atomic_load_n(&replies_dropped, __ATOMIC_RELAXED);
}

#if defined(DDS_HAS_TYPE_DISCOVERY) && __has_include("dds/ddsi/ddsi_typelookup.h")
#include "dds/ddsi/ddsi_typelookup.h"

dds_return_t ddsi_type_ref_proxy(struct ddsi_domaingv *gv, struct ddsi_type **type,
                                 const ddsi_typeinfo_t *type_info, ddsi_typeid_kind_t kind,
                                 const ddsi_guid_t *proxy_guid) {
  (void)gv;
  (void)type_info;
  (void)kind;
  (void)proxy_guid;
  if (type) *type = NULL;
  return DDS_RETCODE_OK;
}

void ddsi_tl_handle_reply(struct ddsi_domaingv *gv, struct ddsi_serdata *sample_common) {
  (void)gv;
  (void)sample_common; /* owned by the caller (handle_typelookup), which releases it */
  __atomic_add_fetch(&replies_dropped, 1, __ATOMIC_RELAXED);
}
#endif
